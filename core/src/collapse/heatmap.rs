//! Heatmaps, the collapse area, and the papers' metrics.

use std::collections::BTreeMap;

use image::{GrayImage, ImageBuffer, Luma};

use crate::scene::{LabelImage, ObjectId};

/// Per-pixel collapse probability in [0, 1], the size of the scene's images.
pub type Heatmap = ImageBuffer<Luma<f32>, Vec<f32>>;

/// Where each object's pixels lie in the instance masks, as indices into the raster. Built once
/// per scene, it makes painting and measuring a heatmap cost the objects' pixels instead of the
/// whole image's, which is what keeps ten heatmaps per scene cheap.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPixels {
    width: u32,
    height: u32,
    /// Raster indices of each id's pixels, indexed by id (index 0, the background, stays empty).
    by_id: Vec<Vec<u32>>,
}

impl ObjectPixels {
    pub fn new(masks: &LabelImage) -> Self {
        // Pushing foreground pixels into per-id lists measured four times faster than a counting
        // sort, whose counter updates for every background pixel form one long dependency chain.
        let mut by_id: Vec<Vec<u32>> = Vec::new();
        for (i, &id) in masks.as_raw().iter().enumerate() {
            if id != 0 {
                let id = usize::from(id);
                if id >= by_id.len() {
                    by_id.resize_with(id + 1, Vec::new);
                }
                by_id[id].push(i as u32);
            }
        }
        Self {
            width: masks.width(),
            height: masks.height(),
            by_id,
        }
    }

    /// The raster indices of one object's pixels, in raster order.
    pub fn of(&self, id: ObjectId) -> &[u32] {
        match usize::from(id) {
            0 => &[],
            i => self.by_id.get(i).map_or(&[], Vec::as_slice),
        }
    }

    pub fn area(&self, id: ObjectId) -> usize {
        self.of(id).len()
    }

    /// A heatmap with each object's pixels set to its probability (clamped to [0, 1]) and the
    /// background at 0.
    pub fn paint(&self, probability: &BTreeMap<ObjectId, f32>) -> Heatmap {
        let mut data = vec![0.0f32; self.width as usize * self.height as usize];
        for (&id, &p) in probability {
            let p = p.clamp(0.0, 1.0);
            for &i in self.of(id) {
                data[i as usize] = p;
            }
        }
        Heatmap::from_raw(self.width, self.height, data).expect("sized like the masks")
    }
}

/// Paints each object's pixels (from the instance masks) with its probability; background 0.
pub fn paint(masks: &LabelImage, probability: &BTreeMap<ObjectId, f32>) -> Heatmap {
    ObjectPixels::new(masks).paint(probability)
}

/// A binary mask (0 or 255) of the given objects' pixels: the form of a ground-truth collapse
/// mask.
pub fn mask_of_objects(masks: &LabelImage, ids: &[ObjectId]) -> GrayImage {
    let top = ids.iter().copied().max().unwrap_or(0) as usize;
    let mut lut = vec![false; top + 1];
    for &id in ids {
        lut[id as usize] = true;
    }
    let data = masks
        .as_raw()
        .iter()
        .map(|&id| {
            if id != 0 && lut.get(id as usize).copied().unwrap_or(false) {
                255
            } else {
                0
            }
        })
        .collect();
    GrayImage::from_raw(masks.width(), masks.height(), data).expect("sized like the masks")
}

/// The collapse score cp of paper 000 eq. 3 for every object: the share of its pixels inside the
/// collapse area R_C (heatmap >= `threshold`), area(R_C ∩ R_O) / area(R_O).
pub fn collapse_scores(
    heatmap: &Heatmap,
    masks: &LabelImage,
    threshold: f32,
) -> BTreeMap<ObjectId, f64> {
    let mut inside: BTreeMap<ObjectId, (usize, usize)> = BTreeMap::new();
    for (&id, &p) in masks.as_raw().iter().zip(heatmap.as_raw()) {
        if id == 0 {
            continue;
        }
        let e = inside.entry(id).or_insert((0, 0));
        e.1 += 1;
        if p >= threshold {
            e.0 += 1;
        }
    }
    inside
        .into_iter()
        .map(|(id, (hit, area))| (id, hit as f64 / area as f64))
        .collect()
}

/// Pixel counts of a thresholded heatmap against a ground-truth mask. Counts add up, so one can
/// pool a whole data set before taking ratios.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub true_positive: u64,
    pub true_negative: u64,
    pub false_positive: u64,
    pub false_negative: u64,
}

impl Counts {
    /// Pixels with heat >= `threshold` count as predicted collapse; mask pixels > 0 as true
    /// collapse.
    pub fn of(heatmap: &Heatmap, truth: &GrayImage, threshold: f32) -> Self {
        Self::tally(
            heatmap
                .as_raw()
                .iter()
                .zip(truth.as_raw())
                .map(|(&p, &t)| (p >= threshold, t > 0)),
        )
    }

    /// Pixels > 0 in `predicted` count as predicted collapse, pixels > 0 in `truth` as true
    /// collapse: one label scored against another.
    pub fn of_masks(predicted: &GrayImage, truth: &GrayImage) -> Self {
        Self::tally(
            predicted
                .as_raw()
                .iter()
                .zip(truth.as_raw())
                .map(|(&p, &t)| (p > 0, t > 0)),
        )
    }

    /// Counts of (predicted, true) pixel pairs.
    fn tally(pixels: impl Iterator<Item = (bool, bool)>) -> Self {
        let mut c = Counts::default();
        for pair in pixels {
            match pair {
                (true, true) => c.true_positive += 1,
                (false, false) => c.true_negative += 1,
                (true, false) => c.false_positive += 1,
                (false, true) => c.false_negative += 1,
            }
        }
        c
    }

    pub fn add(&mut self, other: &Counts) {
        self.true_positive += other.true_positive;
        self.true_negative += other.true_negative;
        self.false_positive += other.false_positive;
        self.false_negative += other.false_negative;
    }

    /// Pixel accuracy (paper 001 eq. 10), IoU (eq. 11) and precision. A ratio whose denominator
    /// is zero (nothing predicted and nothing true) counts as 1: there was nothing to get wrong.
    pub fn metrics(&self) -> HeatmapMetrics {
        let ratio = |num: u64, den: u64| {
            if den == 0 {
                1.0
            } else {
                num as f64 / den as f64
            }
        };
        let (tp, tn, fp, fn_) = (
            self.true_positive,
            self.true_negative,
            self.false_positive,
            self.false_negative,
        );
        HeatmapMetrics {
            pixel_accuracy: ratio(tp + tn, tp + tn + fp + fn_),
            iou: ratio(tp, tp + fp + fn_),
            precision: ratio(tp, tp + fp),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatmapMetrics {
    pub pixel_accuracy: f64,
    pub iou: f64,
    pub precision: f64,
}

impl HeatmapMetrics {
    /// The mean of several samples' metrics (each sample weighs the same).
    pub fn mean(all: &[HeatmapMetrics]) -> Option<HeatmapMetrics> {
        if all.is_empty() {
            return None;
        }
        let n = all.len() as f64;
        Some(HeatmapMetrics {
            pixel_accuracy: all.iter().map(|m| m.pixel_accuracy).sum::<f64>() / n,
            iou: all.iter().map(|m| m.iou).sum::<f64>() / n,
            precision: all.iter().map(|m| m.precision).sum::<f64>() / n,
        })
    }
}

/// The metrics of one heatmap against one mask at a threshold (the papers use 0.5).
pub fn metrics(heatmap: &Heatmap, truth: &GrayImage, threshold: f32) -> HeatmapMetrics {
    Counts::of(heatmap, truth, threshold).metrics()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn masks() -> LabelImage {
        // 4x2: ids 1 1 2 0 / 1 1 2 3
        LabelImage::from_raw(4, 2, vec![1, 1, 2, 0, 1, 1, 2, 3]).unwrap()
    }

    #[test]
    fn object_pixels_index_the_masks() {
        let px = ObjectPixels::new(&masks());
        assert_eq!(px.of(1), &[0, 1, 4, 5]);
        assert_eq!(px.of(2), &[2, 6]);
        assert_eq!(px.of(3), &[7]);
        assert_eq!(px.of(9), &[] as &[u32]);
        assert_eq!(px.area(1), 4);
    }

    #[test]
    fn paint_and_scores() {
        let heat = paint(&masks(), &[(1, 0.8), (2, 0.2)].into());
        assert_eq!(heat.as_raw(), &[0.8, 0.8, 0.2, 0.0, 0.8, 0.8, 0.2, 0.0]);
        let cp = collapse_scores(&heat, &masks(), 0.5);
        assert_eq!(cp[&1], 1.0);
        assert_eq!(cp[&2], 0.0);
        assert_eq!(cp[&3], 0.0);
    }

    #[test]
    fn metrics_follow_the_papers_definitions() {
        let truth = mask_of_objects(&masks(), &[1, 3]);
        assert_eq!(truth.as_raw(), &[255, 255, 0, 0, 255, 255, 0, 255]);
        // Predict object 1 and object 2: TP 4, FP 2, FN 1, TN 1.
        let heat = paint(&masks(), &[(1, 0.9), (2, 0.6)].into());
        let c = Counts::of(&heat, &truth, 0.5);
        assert_eq!(
            c,
            Counts {
                true_positive: 4,
                true_negative: 1,
                false_positive: 2,
                false_negative: 1
            }
        );
        let m = c.metrics();
        assert!((m.pixel_accuracy - 5.0 / 8.0).abs() < 1e-12);
        assert!((m.iou - 4.0 / 7.0).abs() < 1e-12);
        assert!((m.precision - 4.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn nothing_predicted_and_nothing_true_is_perfect() {
        let heat = paint(&masks(), &BTreeMap::new());
        let truth = mask_of_objects(&masks(), &[]);
        let m = metrics(&heat, &truth, 0.5);
        assert_eq!((m.pixel_accuracy, m.iou, m.precision), (1.0, 1.0, 1.0));
    }
}
