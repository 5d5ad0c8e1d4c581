//! The support graph: objects as nodes, SUPP(X, Y) as a scored edge X -> Y.

use std::collections::BTreeMap;

use petgraph::Direction;
use petgraph::algo::tarjan_scc;
use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::EdgeRef;

use crate::scene::ObjectId;

/// A scored support relation: supporter, supported, score.
pub type Edge = (ObjectId, ObjectId, f64);

#[derive(Debug, Clone)]
pub struct SupportGraph {
    graph: DiGraph<ObjectId, f64>,
    nodes: BTreeMap<ObjectId, NodeIndex>,
}

impl SupportGraph {
    /// A graph of the given objects and relations; objects named only by a relation are added.
    pub fn new(
        objects: impl IntoIterator<Item = ObjectId>,
        edges: impl IntoIterator<Item = Edge>,
    ) -> Self {
        let mut g = Self {
            graph: DiGraph::new(),
            nodes: BTreeMap::new(),
        };
        for id in objects {
            g.node(id);
        }
        for (s, t, score) in edges {
            if s == t {
                continue;
            }
            let (a, b) = (g.node(s), g.node(t));
            g.graph.add_edge(a, b, score);
        }
        g
    }

    fn node(&mut self, id: ObjectId) -> NodeIndex {
        *self
            .nodes
            .entry(id)
            .or_insert_with(|| self.graph.add_node(id))
    }

    /// All objects, in id order.
    pub fn objects(&self) -> Vec<ObjectId> {
        self.nodes.keys().copied().collect()
    }

    /// All relations, sorted by (supporter, supported).
    pub fn edges(&self) -> Vec<Edge> {
        let mut out: Vec<Edge> = self
            .graph
            .edge_references()
            .map(|e| (self.graph[e.source()], self.graph[e.target()], *e.weight()))
            .collect();
        out.sort_by_key(|e| (e.0, e.1));
        out
    }

    fn neighbours(&self, id: ObjectId, dir: Direction) -> Vec<(ObjectId, f64)> {
        let Some(&n) = self.nodes.get(&id) else {
            return Vec::new();
        };
        let mut out: Vec<(ObjectId, f64)> = self
            .graph
            .edges_directed(n, dir)
            .map(|e| {
                let other = if dir == Direction::Outgoing {
                    e.target()
                } else {
                    e.source()
                };
                (self.graph[other], *e.weight())
            })
            .collect();
        out.sort_by_key(|(id, _)| *id);
        out
    }

    /// The objects that hold `id` up, with scores.
    pub fn supporters(&self, id: ObjectId) -> Vec<(ObjectId, f64)> {
        self.neighbours(id, Direction::Incoming)
    }

    /// The objects `id` holds up, with scores.
    pub fn supported(&self, id: ObjectId) -> Vec<(ObjectId, f64)> {
        self.neighbours(id, Direction::Outgoing)
    }

    /// Objects that support nothing: pulling one out drops nothing.
    pub fn free(&self) -> Vec<ObjectId> {
        self.nodes
            .iter()
            .filter(|(_, n)| {
                self.graph
                    .edges_directed(**n, Direction::Outgoing)
                    .next()
                    .is_none()
            })
            .map(|(id, _)| *id)
            .collect()
    }

    /// Groups of objects that support each other in a cycle (strongly connected components of
    /// more than one object), each sorted, in order of their smallest id.
    pub fn cycles(&self) -> Vec<Vec<ObjectId>> {
        let mut out: Vec<Vec<ObjectId>> = tarjan_scc(&self.graph)
            .into_iter()
            .filter(|c| c.len() > 1)
            .map(|c| {
                let mut ids: Vec<ObjectId> = c.into_iter().map(|n| self.graph[n]).collect();
                ids.sort_unstable();
                ids
            })
            .collect();
        out.sort();
        out
    }

    /// An acyclic copy: while objects support each other in a cycle, the weakest relation within
    /// the cycle is dropped (ties: the larger (supporter, supported) pair). Returns the copy and
    /// the dropped relations in the order they were dropped.
    pub fn without_cycles(&self) -> (SupportGraph, Vec<Edge>) {
        let mut edges = self.edges();
        let mut broken = Vec::new();
        loop {
            let g = SupportGraph::new(self.objects(), edges.iter().copied());
            let cycles = g.cycles();
            let Some(cycle) = cycles.first() else {
                return (g, broken);
            };
            let weakest = edges
                .iter()
                .enumerate()
                .filter(|(_, (s, t, _))| cycle.contains(s) && cycle.contains(t))
                .min_by(|(_, a), (_, b)| a.2.total_cmp(&b.2).then((b.0, b.1).cmp(&(a.0, a.1))))
                .map(|(i, _)| i)
                .expect("a cycle has edges");
            broken.push(edges.remove(weakest));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn supporters_supported_and_free() {
        let g = SupportGraph::new([1, 2, 3, 4], [(1, 2, 0.9), (2, 3, 0.8), (1, 3, 0.2)]);
        assert_eq!(g.supporters(3), vec![(1, 0.2), (2, 0.8)]);
        assert_eq!(g.supported(1), vec![(2, 0.9), (3, 0.2)]);
        assert_eq!(g.free(), vec![3, 4]);
        assert!(g.cycles().is_empty());
    }

    #[test]
    fn a_three_object_cycle_is_found_and_broken_at_its_weakest_edge() {
        let g = SupportGraph::new(
            [1, 2, 3, 4],
            [(1, 2, 0.9), (2, 3, 0.4), (3, 1, 0.7), (3, 4, 0.5)],
        );
        assert_eq!(g.cycles(), vec![vec![1, 2, 3]]);
        let (dag, broken) = g.without_cycles();
        assert_eq!(broken, vec![(2, 3, 0.4)]);
        assert!(dag.cycles().is_empty());
        assert_eq!(dag.edges().len(), 3);
    }
}
