//! The collapse prediction graph (CPG) of paper 000 III-C and Fig. 6.
//!
//! Rooted at a target, the CPG holds everything the target holds up, directly or through others,
//! with support relations as edges from supporter to supported. An object's level is its depth
//! below the root along the longest chain of support, so that whatever rests on an object always
//! sits deeper than it. Edges that skip levels are pruned (Fig. 6(b)); an object reachable through
//! several parents keeps only the relations from its deepest parents (Fig. 6(c)). Extracting in
//! reverse level order, deepest first, removes every object before anything that holds it up.

use std::collections::BTreeMap;

use super::graph::{Edge, SupportGraph};
use crate::scene::ObjectId;

#[derive(Debug, Clone, PartialEq)]
pub struct Cpg {
    pub root: ObjectId,
    /// Every object in the CPG with its level; the root is at level 0.
    pub levels: BTreeMap<ObjectId, usize>,
    /// The relations kept, between adjacent levels.
    pub edges: Vec<Edge>,
    /// Relations among the CPG's objects that skip a level, pruned.
    pub pruned: Vec<Edge>,
    /// Relations dropped to break support cycles before building.
    pub broken: Vec<Edge>,
}

impl Cpg {
    /// Builds the CPG of `root`. Support cycles are broken at their weakest relation first.
    pub fn new(graph: &SupportGraph, root: ObjectId) -> Self {
        let (dag, broken) = graph.without_cycles();
        let levels = longest_levels(&dag, &[root]);
        let (edges, pruned) = split_by_level(&dag, &levels);
        let members: Vec<ObjectId> = levels.keys().copied().collect();
        let broken = broken
            .into_iter()
            .filter(|(s, t, _)| members.contains(s) || members.contains(t))
            .collect();
        Self {
            root,
            levels,
            edges,
            pruned,
            broken,
        }
    }

    /// The safe extraction order: reverse level order, deepest first (ties by id), the root
    /// last.
    pub fn extraction_order(&self) -> Vec<ObjectId> {
        reverse_level_order(&self.levels)
    }

    /// Objects that hold nothing up within the CPG: the ones that can be pulled out now.
    pub fn leaves(&self) -> Vec<ObjectId> {
        self.levels
            .keys()
            .filter(|id| !self.edges.iter().any(|(s, _, _)| s == *id))
            .copied()
            .collect()
    }
}

/// A safe extraction order for every object of a graph: levels by the longest chain of support
/// from the objects that nothing holds up, deepest first (ties by id). Returns the order and the
/// relations dropped to break cycles.
pub fn scene_order(graph: &SupportGraph) -> (Vec<ObjectId>, Vec<Edge>) {
    let (dag, broken) = graph.without_cycles();
    let roots: Vec<ObjectId> = dag
        .objects()
        .into_iter()
        .filter(|id| dag.supporters(*id).is_empty())
        .collect();
    (reverse_level_order(&longest_levels(&dag, &roots)), broken)
}

fn reverse_level_order(levels: &BTreeMap<ObjectId, usize>) -> Vec<ObjectId> {
    let mut order: Vec<(usize, ObjectId)> = levels.iter().map(|(id, l)| (*l, *id)).collect();
    order.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    order.into_iter().map(|(_, id)| id).collect()
}

/// Levels by the longest path from any of `roots` (level 0) in an acyclic graph, for every object
/// reachable from them.
fn longest_levels(dag: &SupportGraph, roots: &[ObjectId]) -> BTreeMap<ObjectId, usize> {
    let mut levels: BTreeMap<ObjectId, usize> = roots.iter().map(|r| (*r, 0)).collect();
    // Relaxing along edges until nothing deepens terminates on a DAG after at most |V| rounds.
    let edges = dag.edges();
    loop {
        let mut changed = false;
        for (s, t, _) in &edges {
            if let Some(&ls) = levels.get(s) {
                let entry = levels.entry(*t).or_insert(0);
                if *entry < ls + 1 && !roots.contains(t) {
                    *entry = ls + 1;
                    changed = true;
                }
            }
        }
        if !changed {
            return levels;
        }
    }
}

fn split_by_level(
    dag: &SupportGraph,
    levels: &BTreeMap<ObjectId, usize>,
) -> (Vec<Edge>, Vec<Edge>) {
    dag.edges()
        .into_iter()
        .filter(|(s, t, _)| levels.contains_key(s) && levels.contains_key(t))
        .partition(|(s, t, _)| levels[t] == levels[s] + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_comes_apart_from_the_top() {
        let g = SupportGraph::new([1, 2, 3], [(1, 2, 0.9), (2, 3, 0.9)]);
        let cpg = Cpg::new(&g, 1);
        assert_eq!(cpg.levels, [(1, 0), (2, 1), (3, 2)].into());
        assert_eq!(cpg.extraction_order(), vec![3, 2, 1]);
        assert_eq!(cpg.leaves(), vec![3]);
        assert_eq!(scene_order(&g).0, vec![3, 2, 1]);
    }

    #[test]
    fn fig_6c_keeps_only_the_deepest_parent() {
        // T (1) holds up A (2) and C (3); A also holds up C. C sits at level 2 through A, so the
        // direct relation T -> C is pruned and C comes out before A.
        let g = SupportGraph::new(
            [1, 2, 3, 4],
            [(1, 2, 0.8), (1, 3, 0.6), (2, 3, 0.7), (4, 3, 0.5)],
        );
        let cpg = Cpg::new(&g, 1);
        assert_eq!(
            cpg.levels,
            [(1, 0), (2, 1), (3, 2)].into(),
            "4 is not under the target"
        );
        assert_eq!(cpg.edges, vec![(1, 2, 0.8), (2, 3, 0.7)]);
        assert_eq!(cpg.pruned, vec![(1, 3, 0.6)]);
        assert_eq!(cpg.extraction_order(), vec![3, 2, 1]);
    }

    #[test]
    fn a_mutual_pair_left_in_the_graph_is_broken_at_the_weaker_side() {
        let g = SupportGraph::new([1, 2, 3], [(1, 2, 0.9), (2, 1, 0.3), (2, 3, 0.8)]);
        let cpg = Cpg::new(&g, 1);
        assert_eq!(cpg.broken, vec![(2, 1, 0.3)]);
        assert_eq!(cpg.extraction_order(), vec![3, 2, 1]);
    }

    #[test]
    fn a_three_cycle_still_gives_an_order() {
        let g = SupportGraph::new([1, 2, 3], [(1, 2, 0.9), (2, 3, 0.4), (3, 1, 0.7)]);
        let (order, broken) = scene_order(&g);
        assert_eq!(broken, vec![(2, 3, 0.4)]);
        // 3 -> 1 -> 2 remains: 2 first, then 1, then 3.
        assert_eq!(order, vec![2, 1, 3]);
    }

    #[test]
    fn free_objects_are_their_own_level() {
        let g = SupportGraph::new([1, 2, 5], [(1, 2, 0.9)]);
        assert_eq!(scene_order(&g).0, vec![2, 1, 5]);
        let alone = Cpg::new(&g, 5);
        assert_eq!(alone.extraction_order(), vec![5]);
    }
}
