//! Lens distortion: the models ROS's CameraInfo and OpenCV name, and the resampling that turns
//! a distorted image into the pinhole image the rest of perception assumes.
//!
//! Undistorting moves pixels, never depth values: the point seen at a pixel keeps its distance
//! along the optical axis, only where it appears changes. So depth is resampled by nearest
//! neighbour (averaging across an object's edge would invent points between it and the wall
//! behind), colour bilinearly.

use image::{Luma, Rgb};

use crate::scene::{DepthImage, Intrinsics, RgbImage};

/// A lens distortion model with its coefficients, OpenCV's order and meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// Brown-Conrady: radial k1, k2, k3 and tangential p1, p2 (`plumb_bob`, five coefficients
    /// in ROS's order k1, k2, p1, p2, k3).
    PlumbBob { k: [f64; 3], p: [f64; 2] },
    /// OpenCV's rational model: radial (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 +
    /// k6 r^6) and tangential p1, p2 (`rational_polynomial`, eight coefficients k1, k2, p1, p2,
    /// k3, k4, k5, k6).
    RationalPolynomial { k: [f64; 6], p: [f64; 2] },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LensError {
    #[error("distortion model '{0}' is not one Cairn corrects (plumb_bob or rational_polynomial)")]
    UnknownModel(String),
    #[error("{model} takes {expected} coefficients, got {got}")]
    Coefficients {
        model: String,
        expected: usize,
        got: usize,
    },
    #[error("distortion coefficient {index} is not a finite number")]
    NotFinite { index: usize },
}

impl Distortion {
    /// The model CameraInfo names with its coefficients; `None` when every coefficient is zero
    /// (a rectified image). Trailing coefficients beyond the model's (some drivers pad `d`)
    /// must be zero.
    pub fn new(model: &str, d: &[f64]) -> Result<Option<Self>, LensError> {
        if let Some(index) = d.iter().position(|c| !c.is_finite()) {
            return Err(LensError::NotFinite { index });
        }
        if d.iter().all(|&c| c == 0.0) {
            return Ok(None);
        }
        let expected = match model {
            "plumb_bob" => 5,
            "rational_polynomial" => 8,
            _ => return Err(LensError::UnknownModel(model.to_string())),
        };
        // Fewer coefficients than the model's are the leading ones (OpenCV accepts 4 for
        // plumb_bob); more must be padding.
        if d.len() < 4 || d[expected.min(d.len())..].iter().any(|&c| c != 0.0) {
            return Err(LensError::Coefficients {
                model: model.to_string(),
                expected,
                got: d.len(),
            });
        }
        let c = |i: usize| d.get(i).copied().unwrap_or(0.0);
        Ok(Some(match expected {
            5 => Self::PlumbBob {
                k: [c(0), c(1), c(4)],
                p: [c(2), c(3)],
            },
            _ => Self::RationalPolynomial {
                k: [c(0), c(1), c(4), c(5), c(6), c(7)],
                p: [c(2), c(3)],
            },
        }))
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::PlumbBob { .. } => "plumb_bob",
            Self::RationalPolynomial { .. } => "rational_polynomial",
        }
    }

    /// Where the lens puts the ray through the normalised pinhole coordinates (x, y).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let (radial, p) = match self {
            Self::PlumbBob { k, p } => (1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2])), p),
            Self::RationalPolynomial { k, p } => (
                (1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2])))
                    / (1.0 + r2 * (k[3] + r2 * (k[4] + r2 * k[5]))),
                p,
            ),
        };
        (
            x * radial + 2.0 * p[0] * x * y + p[1] * (r2 + 2.0 * x * x),
            y * radial + p[0] * (r2 + 2.0 * y * y) + 2.0 * p[1] * x * y,
        )
    }

    /// For every pixel of the undistorted image, the pixel of the distorted one it comes from
    /// (same intrinsics for both, as ROS's `image_proc` does with the camera matrix K).
    fn source_map(&self, k: &Intrinsics, width: u32, height: u32) -> Vec<(f64, f64)> {
        let mut map = Vec::with_capacity(width as usize * height as usize);
        for v in 0..height {
            for u in 0..width {
                let x = (f64::from(u) - k.cx) / k.fx;
                let y = (f64::from(v) - k.cy) / k.fy;
                let (xd, yd) = self.distort(x, y);
                map.push((k.fx * xd + k.cx, k.fy * yd + k.cy));
            }
        }
        map
    }

    /// The pinhole images of a frame: its depth (a pixel whose source lies outside the
    /// distorted image returns nothing), and a colour image registered to it (one of the
    /// depth's size, seen through the same lens; black outside), bilinearly; a colour image
    /// of another size is left as it is. The map is computed once for both.
    pub fn undistort_frame(
        &self,
        depth: &DepthImage,
        colour: Option<RgbImage>,
        k: &Intrinsics,
    ) -> (DepthImage, Option<RgbImage>) {
        let (w, h) = depth.dimensions();
        let map = self.source_map(k, w, h);
        let colour = colour.map(|c| {
            if c.dimensions() == (w, h) {
                resample_colour(&c, &map)
            } else {
                c
            }
        });
        (resample_depth(depth, &map), colour)
    }
}

/// Each pixel takes the depth of its source pixel (`map`, row by row), nearest neighbour.
fn resample_depth(depth: &DepthImage, map: &[(f64, f64)]) -> DepthImage {
    let (w, h) = depth.dimensions();
    DepthImage::from_fn(w, h, |u, v| {
        let (su, sv) = map[(v * w + u) as usize];
        let (su, sv) = (su.round(), sv.round());
        if su < 0.0 || sv < 0.0 || su >= f64::from(w) || sv >= f64::from(h) {
            Luma([0.0])
        } else {
            *depth.get_pixel(su as u32, sv as u32)
        }
    })
}

/// Each pixel takes the colour at its source point (`map`, row by row), bilinearly.
fn resample_colour(rgb: &RgbImage, map: &[(f64, f64)]) -> RgbImage {
    let (w, h) = rgb.dimensions();
    RgbImage::from_fn(w, h, |u, v| {
        let (su, sv) = map[(v * w + u) as usize];
        // Inside the image as far as depth's rounding reaches, half a pixel past the last
        // centre, so both images lose the same border.
        if su < -0.5 || sv < -0.5 || su >= f64::from(w) - 0.5 || sv >= f64::from(h) - 0.5 {
            return Rgb([0, 0, 0]);
        }
        let (su, sv) = (
            su.clamp(0.0, f64::from(w - 1)),
            sv.clamp(0.0, f64::from(h - 1)),
        );
        let (x0, y0) = (su.floor() as u32, sv.floor() as u32);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (su - f64::from(x0), sv - f64::from(y0));
        let px = |x, y| rgb.get_pixel(x, y).0.map(f64::from);
        let (a, b, c, d) = (px(x0, y0), px(x1, y0), px(x0, y1), px(x1, y1));
        Rgb(std::array::from_fn(|i| {
            let top = a[i] + fx * (b[i] - a[i]);
            let bottom = c[i] + fx * (d[i] - c[i]);
            (top + fy * (bottom - top)).round().clamp(0.0, 255.0) as u8
        }))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics() -> Intrinsics {
        Intrinsics {
            fx: 300.0,
            fy: 300.0,
            cx: 159.5,
            cy: 119.5,
        }
    }

    #[test]
    fn camera_info_models_are_read_in_ros_order_and_zeros_mean_rectified() {
        let d = Distortion::new("plumb_bob", &[0.1, -0.2, 0.001, 0.002, 0.05]).unwrap();
        assert_eq!(
            d,
            Some(Distortion::PlumbBob {
                k: [0.1, -0.2, 0.05],
                p: [0.001, 0.002]
            })
        );
        let r = Distortion::new("rational_polynomial", &[1., 2., 3., 4., 5., 6., 7., 8.]).unwrap();
        assert_eq!(
            r,
            Some(Distortion::RationalPolynomial {
                k: [1., 2., 5., 6., 7., 8.],
                p: [3., 4.]
            })
        );
        assert_eq!(Distortion::new("equidistant", &[0.0; 4]), Ok(None));
        assert_eq!(
            Distortion::new("equidistant", &[0.1, 0.0, 0.0, 0.0]),
            Err(LensError::UnknownModel("equidistant".into()))
        );
        assert!(matches!(
            Distortion::new("plumb_bob", &[0.1, 0.0, 0.0, 0.0, 0.0, 0.3]),
            Err(LensError::Coefficients { .. })
        ));
        assert_eq!(
            Distortion::new("plumb_bob", &[0.1, f64::NAN]),
            Err(LensError::NotFinite { index: 1 })
        );
    }

    #[test]
    fn the_rational_model_with_no_denominator_terms_is_plumb_bob() {
        let a = Distortion::new("plumb_bob", &[0.1, -0.05, 0.001, -0.002, 0.01])
            .unwrap()
            .unwrap();
        let b = Distortion::new(
            "rational_polynomial",
            &[0.1, -0.05, 0.001, -0.002, 0.01, 0.0, 0.0, 0.0],
        )
        .unwrap()
        .unwrap();
        for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4)] {
            let (pa, pb) = (a.distort(x, y), b.distort(x, y));
            assert!((pa.0 - pb.0).abs() < 1e-12 && (pa.1 - pb.1).abs() < 1e-12);
        }
    }

    #[test]
    fn a_straight_edge_the_lens_bent_comes_out_straight() {
        // A barrel lens photographs a wall edge at x = 0.3 (normalised) as a curve: render the
        // distorted image by inverting the model per pixel, then undistort it.
        let k = intrinsics();
        let lens = Distortion::new("plumb_bob", &[-0.25, 0.08, 0.0, 0.0, 0.0])
            .unwrap()
            .unwrap();
        let (w, h) = (320, 240);
        let distorted = DepthImage::from_fn(w, h, |u, v| {
            let (xd, yd) = ((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy);
            // Fixed-point inversion of the model: a few steps suffice this close to the axis.
            let (mut x, mut y) = (xd, yd);
            for _ in 0..30 {
                let (dx, dy) = lens.distort(x, y);
                x += xd - dx;
                y += yd - dy;
            }
            Luma([if x < 0.3 { 1.0 } else { 2.0 }])
        });
        let edge_column =
            |img: &DepthImage, v: u32| (0..w).find(|&u| img.get_pixel(u, v).0[0] == 2.0).unwrap();
        // Bent before: the edge's column moves between the middle row and the top row.
        let bent = edge_column(&distorted, 120).abs_diff(edge_column(&distorted, 5));
        assert!(bent >= 3, "the lens bends the edge by {bent} pixels");
        let (straight, _) = lens.undistort_frame(&distorted, None, &k);
        let columns: Vec<u32> = [5, 60, 120, 180, 235]
            .iter()
            .map(|&v| edge_column(&straight, v))
            .collect();
        let expected = (k.cx + 0.3 * k.fx).ceil() as u32;
        assert!(
            columns.iter().all(|c| c.abs_diff(expected) <= 1),
            "{columns:?} against {expected}"
        );
        // Depth values are moved, never blended.
        assert!(straight.iter().all(|z| [0.0, 1.0, 2.0].contains(z)));
    }

    #[test]
    fn colour_is_resampled_with_the_same_map_as_depth() {
        let k = intrinsics();
        let lens = Distortion::new("plumb_bob", &[0.2, 0.0, 0.0, 0.0, 0.0])
            .unwrap()
            .unwrap();
        let rgb = RgbImage::from_fn(320, 240, |u, _| Rgb([(u / 2) as u8, 0, 255]));
        let depth = DepthImage::from_pixel(320, 240, Luma([1.0]));
        let (_, out) = lens.undistort_frame(&depth, Some(rgb), &k);
        let out = out.unwrap();
        // The centre stays put; with k1 > 0 an outer pixel takes its colour from farther out.
        assert_eq!(out.get_pixel(160, 120).0[0], 80);
        assert!(out.get_pixel(300, 120).0[0] > 150);
        assert_eq!(out.get_pixel(300, 120).0[2], 255);
    }
}
