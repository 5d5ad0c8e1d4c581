//! The learned stage: a class-agnostic network that reads depth alone and marks the goods and
//! the boundaries between objects (UOIS-Net's idea, Xie et al.: masks learned from synthetic
//! depth transfer to real cameras). It was trained on Cairn's renderer under every sensor
//! profile, with cameras, distances, 8-bit depth windows and holes randomised
//! (`training/segment_model.py`, `training/segment_train.py`); the objects are cut out of its
//! two maps here: goods pixels on no boundary fall into connected cores, and every other goods
//! pixel joins the core nearest to it through the goods.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex, OnceLock};

use tract_onnx::prelude::*;

use super::organize::NONE;
use super::resolution::reduce_depth;
use crate::scene::DepthImage;

/// The network shipped with Cairn.
const BUNDLED_MODEL: &[u8] = include_bytes!("../../../assets/segment-model.onnx");

/// Input channels, as `training/segment_model.py` computes them.
const CHANNELS: usize = 4;
/// Depth relative to the frame's median is given in units of this many metres.
const DEPTH_SPREAD: f32 = 0.25;
/// Surface slopes (depth change per metre sideways) are clipped to this and divided by it.
const SLOPE_LIMIT: f32 = 4.0;
/// The network halves its input four times: each side must be a multiple of this.
const STRIDE: usize = 16;

/// The learned stage could not run.
#[derive(Debug, Clone, thiserror::Error)]
#[error("learned segmentation: {0}")]
pub struct LearnedError(String);

fn model_error(e: impl std::fmt::Display) -> LearnedError {
    LearnedError(format!("{e:#}"))
}

type Plan = Arc<TypedRunnableModel>;

/// The network, and one optimised plan per input size (a camera gives every frame one size).
struct SegmentNetwork {
    model: InferenceModel,
    plans: Mutex<HashMap<(usize, usize), Plan>>,
}

static BUNDLED: OnceLock<Result<SegmentNetwork, LearnedError>> = OnceLock::new();

impl SegmentNetwork {
    fn bundled() -> Result<&'static SegmentNetwork, LearnedError> {
        BUNDLED
            .get_or_init(|| {
                let model = tract_onnx::onnx()
                    .model_for_read(&mut std::io::Cursor::new(BUNDLED_MODEL))
                    .map_err(model_error)?;
                Ok(SegmentNetwork {
                    model,
                    plans: Mutex::new(HashMap::new()),
                })
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    fn plan(&self, height: usize, width: usize) -> Result<Plan, LearnedError> {
        let mut plans = self.plans.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(plan) = plans.get(&(height, width)) {
            return Ok(plan.clone());
        }
        let plan = self
            .model
            .clone()
            .with_input_fact(
                0,
                InferenceFact::from(f32::fact([1, CHANNELS, height, width])),
            )
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(model_error)?;
        plans.insert((height, width), plan.clone());
        Ok(plan)
    }

    /// Goods and boundary probabilities (logits above 0) of a feature tensor.
    fn run(&self, input: Vec<f32>, height: usize, width: usize) -> Result<Maps, LearnedError> {
        let tensor =
            Tensor::from_shape(&[1, CHANNELS, height, width], &input).map_err(model_error)?;
        let outputs = self
            .plan(height, width)?
            .run(tvec![tensor.into_tvalue()])
            .map_err(model_error)?;
        let out = outputs
            .first()
            .ok_or_else(|| LearnedError("the network gave no output".into()))?;
        let values = out
            .try_as_plain_ram()
            .and_then(|v| v.as_slice::<f32>().map(<[f32]>::to_vec))
            .map_err(model_error)?;
        let n = height * width;
        if values.len() != 2 * n {
            return Err(LearnedError(format!(
                "{} output values for two {width}x{height} maps",
                values.len()
            )));
        }
        Ok(Maps {
            width,
            height,
            goods: values[..n].iter().map(|&v| v > 0.0).collect(),
            boundary: values[n..].iter().map(|&v| v > 0.0).collect(),
        })
    }
}

/// The network's two maps, thresholded at even odds.
struct Maps {
    width: usize,
    height: usize,
    goods: Vec<bool>,
    boundary: Vec<bool>,
}

/// The network's input for `depth` (metres, 0 = no return) seen with a focal length of `focal`
/// pixels, padded with "no return" to `width` x `height`: channels first, row-major.
fn features(depth: &DepthImage, focal: f32, width: usize, height: usize) -> Vec<f32> {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    let z = |x: usize, y: usize| -> f32 {
        if x < w && y < h {
            let v = depth.get_pixel(x as u32, y as u32).0[0];
            if v > 0.0 && v.is_finite() { v } else { 0.0 }
        } else {
            0.0
        }
    };
    let mut returns: Vec<f32> = depth
        .pixels()
        .map(|p| p.0[0])
        .filter(|&v| v > 0.0 && v.is_finite())
        .collect();
    let n = width * height;
    let mut out = vec![0.0; CHANNELS * n];
    if returns.is_empty() {
        return out;
    }
    let mid = returns.len() / 2;
    let median = if returns.len() % 2 == 1 {
        *returns.select_nth_unstable_by(mid, f32::total_cmp).1
    } else {
        // numpy's median of an even count: the mean of the two middle values.
        let upper = *returns.select_nth_unstable_by(mid, f32::total_cmp).1;
        let lower = returns[..mid].iter().copied().fold(f32::MIN, f32::max);
        0.5 * (lower + upper)
    };
    let slope = |ahead: f32, behind: f32, here: f32| -> f32 {
        if ahead > 0.0 && behind > 0.0 {
            ((ahead - behind) * 0.5 * focal / here).clamp(-SLOPE_LIMIT, SLOPE_LIMIT) / SLOPE_LIMIT
        } else {
            0.0
        }
    };
    for y in 0..height {
        for x in 0..width {
            let here = z(x, y);
            if here == 0.0 {
                continue;
            }
            let i = y * width + x;
            out[i] = 1.0;
            out[n + i] = (here - median) / DEPTH_SPREAD;
            if x > 0 && x + 1 < width {
                out[2 * n + i] = slope(z(x + 1, y), z(x - 1, y), here);
            }
            if y > 0 && y + 1 < height {
                out[3 * n + i] = slope(z(x, y + 1), z(x, y - 1), here);
            }
        }
    }
    out
}

/// Objects out of the two maps: 4-connected cores of goods on no boundary (cores under
/// `min_core` pixels dropped), then every goods pixel given to the core it reaches first
/// through goods pixels, 8-connected. Labels 0.. per pixel, `NONE` where no object is.
fn cut(maps: &Maps, min_core: usize) -> Vec<u32> {
    let (w, h) = (maps.width, maps.height);
    let n = w * h;
    let mut labels = vec![NONE; n];
    let mut next = 0u32;
    let mut stack = Vec::new();
    let mut members = Vec::new();
    for start in 0..n {
        if labels[start] != NONE || !maps.goods[start] || maps.boundary[start] {
            continue;
        }
        members.clear();
        labels[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            members.push(i);
            let (x, y) = (i % w, i / w);
            let neighbours = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            for j in neighbours.into_iter().flatten() {
                if labels[j] == NONE && maps.goods[j] && !maps.boundary[j] {
                    labels[j] = next;
                    stack.push(j);
                }
            }
        }
        if members.len() < min_core {
            for &i in &members {
                labels[i] = u32::MAX - 1;
            }
        } else {
            next += 1;
        }
    }
    // Dropped cores are goods again, free to join a kept one.
    let mut queue: VecDeque<usize> = VecDeque::new();
    for (i, l) in labels.iter_mut().enumerate() {
        if *l == u32::MAX - 1 {
            *l = NONE;
        }
        if *l != NONE {
            queue.push_back(i);
        }
    }
    while let Some(i) = queue.pop_front() {
        let (x, y) = ((i % w) as i64, (i / w) as i64);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (xx, yy) = (x + dx, y + dy);
                if xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 {
                    continue;
                }
                let j = yy as usize * w + xx as usize;
                if labels[j] == NONE && maps.goods[j] {
                    labels[j] = labels[i];
                    queue.push_back(j);
                }
            }
        }
    }
    labels
}

/// Object labels for the working grid of `depth` (metres, seen with focal length `focal`
/// pixels): the network runs at half that resolution, each working pixel takes the label of
/// the network pixel it falls in, and only pixels `keep` allows (a return, not the shelf) get
/// one. `NONE` elsewhere.
pub(super) fn learned_labels(
    depth: &DepthImage,
    focal: f32,
    keep: &[bool],
    min_core: usize,
) -> Result<Vec<u32>, LearnedError> {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    let small = reduce_depth(depth, 2);
    let (sw, sh) = (small.width() as usize, small.height() as usize);
    if sw == 0 || sh == 0 {
        return Ok(vec![NONE; w * h]);
    }
    let (pw, ph) = (sw.div_ceil(STRIDE) * STRIDE, sh.div_ceil(STRIDE) * STRIDE);
    let network = SegmentNetwork::bundled()?;
    let maps = network.run(features(&small, focal * 0.5, pw, ph), ph, pw)?;
    let labels = cut(&maps, min_core);
    Ok((0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) / 2, (i / w) / 2);
            if keep[i] && x < sw && y < sh {
                labels[y * pw + x]
            } else {
                NONE
            }
        })
        .collect())
}

/// Objects of another method cut where the network cuts them: an object the network sees as
/// two or more (each part at least `split_share` of it and `min_pixels`) becomes those parts,
/// each of its pixels going to the part the network puts it in (or the largest part). Objects
/// are never joined: where the network's boundary leaks, it would join what the other method
/// kept apart.
pub(super) fn regroup(labels: &mut [u32], learned: &[u32], min_pixels: usize, split_share: f64) {
    let mut overlap: HashMap<(u32, u32), usize> = HashMap::new();
    let mut size: HashMap<u32, usize> = HashMap::new();
    for (&r, &l) in labels.iter().zip(learned) {
        if r == NONE {
            continue;
        }
        *size.entry(r).or_default() += 1;
        if l != NONE {
            *overlap.entry((r, l)).or_default() += 1;
        }
    }
    let mut next = labels
        .iter()
        .filter(|&&l| l != NONE)
        .max()
        .map_or(0, |&l| l + 1);
    let mut parts: HashMap<(u32, u32), u32> = HashMap::new();
    let mut largest: HashMap<u32, (usize, u32)> = HashMap::new();
    for (&(r, l), &n) in &overlap {
        let least = (min_pixels as f64).max(split_share * size[&r] as f64);
        if n as f64 >= least {
            parts.insert((r, l), 0);
        }
        let e = largest.entry(r).or_insert((0, l));
        if (n, std::cmp::Reverse(l)) > (e.0, std::cmp::Reverse(e.1)) {
            *e = (n, l);
        }
    }
    let mut split: HashMap<u32, usize> = HashMap::new();
    for &(r, _) in parts.keys() {
        *split.entry(r).or_default() += 1;
    }
    let mut keys: Vec<(u32, u32)> = parts.keys().copied().collect();
    keys.sort_unstable();
    for key in keys {
        if split[&key.0] >= 2 {
            parts.insert(key, next);
            next += 1;
        } else {
            parts.remove(&key);
        }
    }
    for (r, &l) in labels.iter_mut().zip(learned) {
        if *r == NONE || split.get(r).copied().unwrap_or(0) < 2 {
            continue;
        }
        let owner = if parts.contains_key(&(*r, l)) {
            l
        } else {
            largest[r].1
        };
        if let Some(&id) = parts.get(&(*r, owner)) {
            *r = id;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    fn maps(rows: &[&str]) -> Maps {
        let (w, h) = (rows[0].len(), rows.len());
        let cells: Vec<char> = rows.iter().flat_map(|r| r.chars()).collect();
        Maps {
            width: w,
            height: h,
            goods: cells.iter().map(|&c| c != '.').collect(),
            boundary: cells.iter().map(|&c| c == '|').collect(),
        }
    }

    #[test]
    fn a_boundary_between_goods_keeps_two_objects_apart_and_its_pixels_join_one_of_them() {
        let m = maps(&["###|###", "###|###", "###|###"]);
        let labels = cut(&m, 3);
        assert_ne!(labels[0], labels[6]);
        assert_ne!(labels[0], NONE);
        assert_ne!(labels[3], NONE, "boundary pixels belong to an object");
        assert!(labels.iter().all(|&l| l == labels[0] || l == labels[6]));
    }

    #[test]
    fn a_core_too_small_to_be_an_object_joins_its_neighbour_instead_of_standing_alone() {
        let m = maps(&["#|#####", "||#####", "..#####"]);
        let labels = cut(&m, 3);
        assert!(
            labels
                .iter()
                .zip(&m.goods)
                .all(|(&l, &g)| (l == labels[2]) == g)
        );
    }

    fn grid(rows: &[&str]) -> Vec<u32> {
        rows.iter()
            .flat_map(|r| r.chars())
            .map(|c| c.to_digit(10).unwrap_or(NONE))
            .collect()
    }

    #[test]
    fn an_object_the_network_sees_as_two_is_cut_where_the_network_cuts_it() {
        let mut found = grid(&["1111111", "1111111", "...2222"]);
        let net = grid(&["0001111", "0001111", "...2222"]);
        regroup(&mut found, &net, 3, 0.2);
        assert_ne!(found[0], found[6]);
        assert_eq!(found[0], found[7]);
        assert_eq!(
            found[20], 2,
            "an object the network agrees with keeps its label"
        );
    }

    #[test]
    fn a_sliver_the_network_puts_elsewhere_is_no_reason_to_cut() {
        let mut found = grid(&["1111111", "1111111"]);
        let net = grid(&["0000000", "0000001"]);
        regroup(&mut found, &net, 3, 0.2);
        assert!(found.iter().all(|&l| l == 1));
    }

    #[test]
    fn features_give_returns_depth_about_the_median_and_slope_independent_of_distance() {
        // A plane tilted 45 degrees along x: depth grows by one pixel's footprint per pixel.
        let slope_at = |z0: f32| {
            let focal = 500.0;
            let depth = DepthImage::from_fn(16, 16, |x, _| Luma([z0 * (1.0 + x as f32 / focal)]));
            let f = features(&depth, focal, 16, 16);
            (f[8 * 16 + 8], f[2 * 256 + 8 * 16 + 8])
        };
        let (near, far) = (slope_at(0.5), slope_at(2.0));
        assert_eq!(near.0, 1.0);
        assert!(
            (near.1 - 0.25).abs() < 0.01,
            "slope 1 clipped at 4, scaled by 1/4: {near:?}"
        );
        assert!((near.1 - far.1).abs() < 1e-3);
    }

    #[test]
    fn the_bundled_network_finds_two_boxes_standing_apart_in_front_of_nothing() {
        let depth = DepthImage::from_fn(320, 240, |x, y| {
            let on = |x0, x1| (x0..x1).contains(&x) && (60..220).contains(&y);
            Luma([if on(40, 140) {
                0.6
            } else if on(180, 290) {
                0.65
            } else {
                0.0
            }])
        });
        let keep: Vec<bool> = depth.pixels().map(|p| p.0[0] > 0.0).collect();
        let labels = learned_labels(&depth, 260.0, &keep, 6).expect("the bundled network runs");
        let at = |x: usize, y: usize| labels[y * 320 + x];
        assert_ne!(at(90, 140), NONE);
        assert_ne!(at(235, 140), NONE);
        assert_ne!(at(90, 140), at(235, 140));
        assert_eq!(at(10, 10), NONE);
    }
}
