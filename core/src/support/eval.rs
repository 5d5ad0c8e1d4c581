//! Precision and recall of inferred support relations against ground truth (paper 000 eqs. 4-5).

use std::collections::BTreeSet;

use crate::scene::ObjectId;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrecisionRecall {
    pub precision: f64,
    pub recall: f64,
    /// |E_HYP ∩ E_GT|, |E_HYP|, |E_GT|.
    pub matched: usize,
    pub hypothesised: usize,
    pub truth: usize,
}

/// Precision |E_HYP ∩ E_GT| / |E_HYP| and recall |E_HYP ∩ E_GT| / |E_GT|. An empty hypothesis has
/// precision 1 (it claims nothing false) and an empty ground truth recall 1 (nothing to miss).
pub fn precision_recall(
    hypothesis: impl IntoIterator<Item = (ObjectId, ObjectId)>,
    truth: impl IntoIterator<Item = (ObjectId, ObjectId)>,
) -> PrecisionRecall {
    let hyp: BTreeSet<(ObjectId, ObjectId)> = hypothesis.into_iter().collect();
    let gt: BTreeSet<(ObjectId, ObjectId)> = truth.into_iter().collect();
    let matched = hyp.intersection(&gt).count();
    let ratio = |n: usize, d: usize| if d == 0 { 1.0 } else { n as f64 / d as f64 };
    PrecisionRecall {
        precision: ratio(matched, hyp.len()),
        recall: ratio(matched, gt.len()),
        matched,
        hypothesised: hyp.len(),
        truth: gt.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_ratios() {
        let pr = precision_recall([(1, 2), (2, 3), (4, 5)], [(1, 2), (2, 3), (3, 4), (5, 6)]);
        assert!((pr.precision - 2.0 / 3.0).abs() < 1e-12);
        assert!((pr.recall - 0.5).abs() < 1e-12);
        let none = precision_recall([], []);
        assert_eq!((none.precision, none.recall), (1.0, 1.0));
        let missed = precision_recall([], [(1, 2)]);
        assert_eq!((missed.precision, missed.recall), (1.0, 0.0));
    }
}
