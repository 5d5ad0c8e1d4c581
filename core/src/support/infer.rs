//! Support relations from collapse heatmaps, after paper 000 III-B.
//!
//! For each target X and its heatmap: the collapse area R_C is where the heatmap reaches
//! `collapse_threshold`. Every other object O that lies in R_C enough is a candidate for
//! SUPP(X, O). A candidate stays only if X and O are in pseudo-direct contact: their 2D boxes,
//! each enlarged by a margin, overlap with an IoU above `adjacency_threshold`. That drops objects
//! that fall only because something between them and X falls. Where SUPP(X, Y) and SUPP(Y, X)
//! both appear the pair is mutual; planning keeps the direction with the higher collapse score
//! (paper 000 III-C).
//!
//! "In R_C enough" is where Cairn departs from the letter of III-B, which thresholds
//! IoU(R_O, R_C) (eq. 2). When k objects fall together, each one's IoU with their common collapse
//! area is at most about 1/k, so a small box under a large collapse (IoU 0.007 in the default
//! sample scene) is missed at any threshold that also rejects noise. The default rule thresholds
//! the collapse score of eq. 3 instead, area(R_O ∩ R_C) / area(R_O), which does not shrink with
//! the size of the fall; the IoU rule remains available. Measured on the sample scenes with the
//! physics predictor: IoU > 0.05 gives precision 0.966 and recall 0.967, the collapse score > 0.5
//! gives 0.965 and 0.992.

use std::collections::BTreeMap;

use rayon::prelude::*;

use crate::collapse::{ObjectPixels, Prediction};
use crate::scene::{ObjectId, PixelBox, Scene};

/// How a candidate's overlap with the collapse area is measured and thresholded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CandidateRule {
    /// IoU(R_O, R_C) > threshold, paper 000 eq. 2.
    Iou(f64),
    /// area(R_O ∩ R_C) / area(R_O) > threshold: the collapse score of eq. 3.
    Coverage(f64),
}

/// Every threshold of support inference in one place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportConfig {
    /// Heatmap value from which a pixel belongs to the collapse area R_C. The papers measure
    /// heatmaps at 0.5.
    pub collapse_threshold: f32,
    pub candidate: CandidateRule,
    /// Each 2D box grows by this share of the image width on every side before the adjacency
    /// test (0.02: 13 px at 640 x 480, about 1 cm at the shelf's depth).
    pub box_margin: f64,
    /// Pseudo-direct contact when the enlarged boxes' IoU exceeds this.
    pub adjacency_threshold: f64,
    pub adjacency: Adjacency,
}

/// The pseudo-direct contact test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Adjacency {
    /// Paper 000: the enlarged 2D boxes overlap.
    Boxes,
    /// Cairn's refinement for a frontal camera, where boxes of objects one behind the other
    /// overlap without touching: the enlarged boxes overlap *and* somewhere along the objects'
    /// common border, within the margin, their depths differ by at most `max_gap` metres.
    BoxesAndDepth { max_gap: f32 },
}

/// The candidate threshold each rule uses unless told otherwise.
pub const DEFAULT_IOU_THRESHOLD: f64 = 0.05;
pub const DEFAULT_COVERAGE_THRESHOLD: f64 = 0.5;

impl Default for SupportConfig {
    fn default() -> Self {
        Self {
            collapse_threshold: 0.5,
            candidate: CandidateRule::Coverage(DEFAULT_COVERAGE_THRESHOLD),
            box_margin: 0.02,
            adjacency_threshold: 0.0,
            adjacency: Adjacency::Boxes,
        }
    }
}

/// An inferred SUPP(supporter, supported) with what the supported object's overlap with the
/// supporter's collapse area measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InferredRelation {
    pub supporter: ObjectId,
    pub supported: ObjectId,
    /// The collapse score cp (eq. 3): the share of the supported object's pixels in R_C.
    pub score: f64,
    /// IoU(R_O, R_C) (eq. 2).
    pub iou: f64,
    /// Mean heatmap value over the supported object's pixels: breaks ties between equal scores.
    pub heat: f64,
    /// SUPP(supported, supporter) was inferred too.
    pub mutual: bool,
}

impl InferredRelation {
    fn rank(&self) -> (f64, f64) {
        (self.score, self.heat)
    }
}

/// The result of inference.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Inference {
    /// What planning uses: every relation, with only the higher-scored direction of each mutual
    /// pair. Sorted by (supporter, supported).
    pub relations: Vec<InferredRelation>,
    /// The lower-scored directions of mutual pairs, set aside.
    pub mutual_dropped: Vec<InferredRelation>,
}

impl Inference {
    /// Everything inferred, both directions of mutual pairs included: the hypothesis that
    /// precision and recall (eqs. 4-5) measure.
    pub fn detected(&self) -> Vec<InferredRelation> {
        let mut all: Vec<InferredRelation> = self
            .relations
            .iter()
            .chain(&self.mutual_dropped)
            .copied()
            .collect();
        all.sort_by_key(|r| (r.supporter, r.supported));
        all
    }
}

fn enlarged(b: &PixelBox, margin: f64) -> [f64; 4] {
    [
        f64::from(b.x) - margin,
        f64::from(b.y) - margin,
        f64::from(b.right()) + margin,
        f64::from(b.bottom()) + margin,
    ]
}

/// IoU of two boxes given as [x0, y0, x1, y1].
fn box_iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |r: &[f64; 4]| (r[2] - r[0]) * (r[3] - r[1]);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 { 0.0 } else { inter / union }
}

/// Whether two objects are in pseudo-direct contact.
pub fn adjacent(scene: &Scene, a: ObjectId, b: ObjectId, config: &SupportConfig) -> bool {
    let margin = config.box_margin * f64::from(scene.camera.width);
    let (Some(oa), Some(ob)) = (scene.object(a), scene.object(b)) else {
        return false;
    };
    let (ea, eb) = (enlarged(&oa.bbox, margin), enlarged(&ob.bbox, margin));
    if box_iou(&ea, &eb) <= config.adjacency_threshold {
        return false;
    }
    match config.adjacency {
        Adjacency::Boxes => true,
        Adjacency::BoxesAndDepth { max_gap } => {
            depth_continuous(scene, (a, &ea), (b, &eb), margin.ceil() as i64, max_gap)
        }
    }
}

/// Whether some border pixel of `a` has a pixel of `b` within `radius` whose depth is within
/// `max_gap` of its own. Only the overlap of the two enlarged boxes is searched.
fn depth_continuous(
    scene: &Scene,
    (a, ea): (ObjectId, &[f64; 4]),
    (b, eb): (ObjectId, &[f64; 4]),
    radius: i64,
    max_gap: f32,
) -> bool {
    let (w, h) = (
        i64::from(scene.camera.width),
        i64::from(scene.camera.height),
    );
    let x0 = ea[0].max(eb[0]).floor().max(0.0) as i64;
    let y0 = ea[1].max(eb[1]).floor().max(0.0) as i64;
    let x1 = (ea[2].min(eb[2]).ceil() as i64).min(w);
    let y1 = (ea[3].min(eb[3]).ceil() as i64).min(h);
    let id = |x: i64, y: i64| -> u16 {
        if x < 0 || y < 0 || x >= w || y >= h {
            0
        } else {
            scene.masks.get_pixel(x as u32, y as u32).0[0]
        }
    };
    let depth = |x: i64, y: i64| scene.depth.get_pixel(x as u32, y as u32).0[0];
    for y in y0..y1 {
        for x in x0..x1 {
            if id(x, y) != a {
                continue;
            }
            let border = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|(dx, dy)| id(x + dx, y + dy) != a);
            let za = depth(x, y);
            if !border || za <= 0.0 {
                continue;
            }
            for qy in (y - radius).max(0)..(y + radius + 1).min(h) {
                for qx in (x - radius).max(0)..(x + radius + 1).min(w) {
                    if id(qx, qy) == b {
                        let zb = depth(qx, qy);
                        if zb > 0.0 && (za - zb).abs() <= max_gap {
                            return true;
                        }
                    }
                }
            }
        }
    }
    false
}

/// Infers support relations from one heatmap per target; targets are scanned in parallel.
pub fn infer(scene: &Scene, predictions: &[Prediction], config: &SupportConfig) -> Inference {
    // Where each object's pixels are does not depend on the target: index them once.
    let pixels = ObjectPixels::new(&scene.masks);
    let want = (scene.camera.width, scene.camera.height);
    let found: Vec<InferredRelation> = predictions
        .par_iter()
        // A heatmap of another size cannot be read against these masks (`analyse` reports it).
        .filter(|p| p.heatmap.dimensions() == want)
        .flat_map_iter(|p| relations_of(scene, p, &pixels, config))
        .collect();
    resolve_mutual(found)
}

/// The relations one target's heatmap shows.
fn relations_of(
    scene: &Scene,
    p: &Prediction,
    pixels: &ObjectPixels,
    config: &SupportConfig,
) -> Vec<InferredRelation> {
    let heat = p.heatmap.as_raw();
    let threshold = config.collapse_threshold;
    let collapse_area = count_hot(heat.iter().copied(), threshold);
    let mut found = Vec::new();
    for o in &scene.objects {
        let own = pixels.of(o.id);
        let hot = count_hot(own.iter().map(|&i| heat[i as usize]), threshold);
        let area = own.len() as u64;
        if o.id == p.target || hot == 0 {
            continue;
        }
        let iou = hot as f64 / (area + collapse_area - hot) as f64;
        let score = hot as f64 / area as f64;
        let candidate = match config.candidate {
            CandidateRule::Iou(t) => iou > t,
            CandidateRule::Coverage(t) => score > t,
        };
        if candidate && adjacent(scene, p.target, o.id, config) {
            let sum: f64 = own.iter().map(|&i| f64::from(heat[i as usize])).sum();
            found.push(InferredRelation {
                supporter: p.target,
                supported: o.id,
                score,
                iou,
                heat: sum / area as f64,
                mutual: false,
            });
        }
    }
    found
}

/// How many values reach the threshold. Sums of 0/1 in u32 (enough for any image Cairn accepts)
/// rather than filter-and-count, so that the compiler vectorises the scan.
fn count_hot(values: impl Iterator<Item = f32>, threshold: f32) -> u64 {
    u64::from(values.map(|h| u32::from(h >= threshold)).sum::<u32>())
}

/// Flags mutual pairs and keeps only the higher-ranked direction of each: higher collapse score,
/// then higher mean heat, then the lower supporter id, so the result is deterministic.
fn resolve_mutual(mut found: Vec<InferredRelation>) -> Inference {
    let index: BTreeMap<(ObjectId, ObjectId), (f64, f64)> = found
        .iter()
        .map(|r| ((r.supporter, r.supported), r.rank()))
        .collect();
    let mut out = Inference::default();
    found.sort_by_key(|r| (r.supporter, r.supported));
    for mut r in found {
        match index.get(&(r.supported, r.supporter)) {
            None => out.relations.push(r),
            Some(&reverse) => {
                r.mutual = true;
                let keep = r.rank() > reverse || (r.rank() == reverse && r.supporter < r.supported);
                if keep {
                    out.relations.push(r);
                } else {
                    out.mutual_dropped.push(r);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(s: ObjectId, t: ObjectId, score: f64) -> InferredRelation {
        InferredRelation {
            supporter: s,
            supported: t,
            score,
            iou: score,
            heat: score,
            mutual: false,
        }
    }

    #[test]
    fn mutual_pairs_keep_the_higher_score() {
        let inf = resolve_mutual(vec![rel(1, 2, 0.4), rel(2, 1, 0.7), rel(2, 3, 0.5)]);
        assert_eq!(inf.relations.len(), 2);
        assert_eq!(
            (inf.relations[0].supporter, inf.relations[0].supported),
            (2, 1)
        );
        assert!(inf.relations[0].mutual);
        assert!(!inf.relations[1].mutual);
        assert_eq!(inf.mutual_dropped.len(), 1);
        assert_eq!(
            (
                inf.mutual_dropped[0].supporter,
                inf.mutual_dropped[0].supported
            ),
            (1, 2)
        );
        assert_eq!(inf.detected().len(), 3);
        // Equal scores fall back to the mean heat.
        let mut a = rel(1, 2, 1.0);
        a.heat = 0.9;
        let mut b = rel(2, 1, 1.0);
        b.heat = 0.6;
        let inf = resolve_mutual(vec![a, b]);
        assert_eq!(
            (inf.relations[0].supporter, inf.relations[0].supported),
            (1, 2)
        );
    }

    #[test]
    fn box_iou_of_enlarged_boxes() {
        let a = [0.0, 0.0, 10.0, 10.0];
        let b = [10.0, 0.0, 20.0, 10.0];
        assert_eq!(box_iou(&a, &b), 0.0, "touching edges do not overlap");
        let grow = |r: [f64; 4]| [r[0] - 1.0, r[1] - 1.0, r[2] + 1.0, r[3] + 1.0];
        assert!(box_iou(&grow(a), &grow(b)) > 0.0);
    }
}
