//! Depth-camera profiles: what a real sensor does to the renderer's perfect depth image.
//!
//! Three profiles besides the ideal camera. `kinect` is the i.i.d. model every figure before
//! the profiles was measured with. `structured-light` and `active-stereo` add the artefacts
//! real frames show: shadows where the second viewpoint (projector or second imager) cannot
//! see, holes on dark and glossy surfaces, depth quantised through the disparity, and flying
//! pixels between the two sides of a depth edge.

use image::Luma;
use nalgebra::{Point3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::NoiseModel;
use crate::scene::{Camera, DepthImage, LabelImage, ObjectId, RgbImage};

/// A depth camera the renderer imitates, by name on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sensor {
    /// The renderer's exact depth.
    Ideal,
    /// Axial noise growing with the square of the distance and drop-outs on depth edges
    /// (Nguyen et al. 2012): the model Cairn's generated figures were first measured with.
    #[default]
    Kinect,
    /// A projector 75 mm beside the camera (Kinect v1, Carmine class): its shadows beside
    /// nearer surfaces, disparity in 1/8 pixel steps, millimetre depth, holes on very dark
    /// print and glossy wrapping.
    StructuredLight,
    /// Two infrared imagers 50 mm apart and a pattern emitter (RealSense D400 class): holes
    /// where the second imager cannot see, noise from a 0.08 pixel disparity error, many
    /// flying pixels, holes on dark and glossy surfaces, the metal shelf included.
    ActiveStereo,
}

impl Sensor {
    pub const ALL: [Sensor; 4] = [
        Sensor::Ideal,
        Sensor::Kinect,
        Sensor::StructuredLight,
        Sensor::ActiveStereo,
    ];

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Ideal => "ideal",
            Sensor::Kinect => "kinect",
            Sensor::StructuredLight => "structured-light",
            Sensor::ActiveStereo => "active-stereo",
        }
    }

    /// The profile's model with its random draws seeded; `None` for the ideal camera.
    pub fn model(self, seed: u64) -> Option<SensorModel> {
        let kinect = NoiseModel::kinect(seed);
        let (noise, artefacts) = match self {
            Sensor::Ideal => return None,
            Sensor::Kinect => (kinect, None),
            Sensor::StructuredLight => (
                NoiseModel {
                    edge_dropout: 0.3,
                    ..kinect
                },
                Some(Artefacts {
                    baseline: 0.075,
                    emitter_offset: 1.0,
                    disparity_step: 1.0 / 8.0,
                    depth_unit: 0.001,
                    dark_level: 40.0,
                    glossy_share: 0.25,
                    glossy_shelf: false,
                    gloss_lobe: 2.5f64.to_radians(),
                    flying: 0.3,
                    min_range: 0.2,
                    max_range: 4.0,
                }),
            ),
            Sensor::ActiveStereo => (
                // A 0.08 pixel disparity error at a D435's 385 pixel focal length and 50 mm
                // baseline: 0.08 / (385 * 0.05) = 4.2 mm at one metre, growing with z squared.
                NoiseModel {
                    sigma_base: 0.0004,
                    sigma_quadratic: 0.0042,
                    sigma_reference: 0.0,
                    edge_dropout: 0.2,
                    ..kinect
                },
                Some(Artefacts {
                    baseline: 0.05,
                    emitter_offset: 0.5,
                    disparity_step: 1.0 / 32.0,
                    depth_unit: 0.001,
                    dark_level: 50.0,
                    glossy_share: 0.25,
                    glossy_shelf: true,
                    gloss_lobe: 3f64.to_radians(),
                    flying: 0.5,
                    min_range: 0.17,
                    max_range: 6.0,
                }),
            ),
        };
        Some(SensorModel {
            sensor: self,
            noise,
            artefacts,
        })
    }
}

impl std::str::FromStr for Sensor {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|p| p.name()).collect();
                format!("unknown sensor '{s}' (expected {})", names.join(", "))
            })
    }
}

/// One profile, seeded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    pub sensor: Sensor,
    /// Axial noise, drop-outs on edges and the colour camera's noise.
    pub noise: NoiseModel,
    /// What a triangulating sensor adds; `None` for the i.i.d. model alone.
    pub artefacts: Option<Artefacts>,
}

impl SensorModel {
    /// The Kinect-class model: today's i.i.d. noise alone.
    pub fn kinect(seed: u64) -> Self {
        Sensor::Kinect
            .model(seed)
            .expect("the kinect profile has a model")
    }

    pub fn seed(&self) -> u64 {
        self.noise.seed
    }
}

/// The artefacts of a sensor that triangulates between the camera and a second viewpoint
/// (a projector or a second imager) along the camera's x axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Artefacts {
    /// Distance from the camera to the second viewpoint along its x axis, metres. A point the
    /// second viewpoint cannot see returns nothing.
    pub baseline: f64,
    /// Where the light source sits along the baseline, as a share of it (1 = at the second
    /// viewpoint, a projector; 0.5 = between two imagers). Glossy surfaces mirror it.
    pub emitter_offset: f64,
    /// Disparity step in pixels; depth is quantised through it. 0 turns it off.
    pub disparity_step: f64,
    /// Unit the depth is written in, metres (a 16-bit image in millimetres). 0 turns it off.
    pub depth_unit: f64,
    /// Brightness (mean of the colour image's channels, 0 to 255) below which returns weaken:
    /// none below half of it, fewer and fewer from it down to half.
    pub dark_level: f64,
    /// Share of the objects wrapped in glossy film, picked by id.
    pub glossy_share: f64,
    /// The shelf is bare metal, and glossy too.
    pub glossy_shelf: bool,
    /// A glossy surface returns nothing where its normal is within this angle of the halfway
    /// direction between the camera and the light: the highlight that blinds the sensor. At
    /// 3 degrees a film-wrapped front facing the camera 0.6 m away loses a disc about 60 mm
    /// across.
    pub gloss_lobe: f64,
    /// Chance that a pixel on a depth edge returns a depth between the edge's two sides.
    pub flying: f64,
    /// Nearest and farthest depth the sensor returns, metres.
    pub min_range: f64,
    pub max_range: f64,
}

impl Artefacts {
    /// The second viewpoint: the camera moved along its own x axis by the baseline.
    pub fn second_view(&self, camera: &Camera) -> Camera {
        Camera {
            pose: camera.pose * Translation3::new(self.baseline, 0.0, 0.0),
            ..*camera
        }
    }

    /// Applies the artefacts to a clean rendering in place: `second` is the depth the second
    /// viewpoint sees of the same scene; `masks` and `rgb` are the clean rendering's. Runs
    /// before the axial noise, and [`Artefacts::quantise`] after it.
    pub fn apply(
        &self,
        camera: &Camera,
        depth: &mut DepthImage,
        second: &DepthImage,
        masks: &LabelImage,
        rgb: &RgbImage,
        seed: u64,
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5E45_0125);
        let (w, h) = depth.dimensions();
        let clean = depth.clone();
        let second_camera = self.second_view(camera);
        let emitter = camera.pose * Point3::new(self.baseline * self.emitter_offset, 0.0, 0.0);
        let eye = camera.position();
        let at = |x: i64, y: i64| -> f32 {
            if x < 0 || y < 0 || x >= i64::from(w) || y >= i64::from(h) {
                0.0
            } else {
                clean.get_pixel(x as u32, y as u32).0[0]
            }
        };
        let point = |x: i64, y: i64| -> Option<Point3<f64>> {
            let z = at(x, y);
            (z > 0.0).then(|| camera.unproject(x as f64, y as f64, f64::from(z)))
        };
        for y in 0..h {
            for x in 0..w {
                // Every pixel draws the same numbers, so the field does not depend on content.
                let dark_roll: f64 = rng.random();
                let fly_roll: f64 = rng.random();
                let fly_mix: f64 = rng.random_range(0.2..0.8);
                let z = clean.get_pixel(x, y).0[0];
                if z <= 0.0 {
                    continue;
                }
                let zf = f64::from(z);
                let (xi, yi) = (i64::from(x), i64::from(y));
                let p = camera.unproject(f64::from(x), f64::from(y), zf);
                let out = zf < self.min_range
                    || zf > self.max_range
                    || self.shadowed(&second_camera, second, &p)
                    || self.too_dark(rgb.get_pixel(x, y).0, dark_roll)
                    || self.is_glossy(masks.get_pixel(x, y).0[0])
                        && normal_at(&point, xi, yi, 0.01).is_some_and(|n| {
                            let halfway =
                                ((eye - p).normalize() + (emitter - p).normalize()).normalize();
                            n.dot(&halfway).abs() > self.gloss_lobe.cos()
                        });
                if out {
                    depth.put_pixel(x, y, Luma([0.0]));
                    continue;
                }
                // A flying pixel: the sensor's window straddled the edge.
                let far_side = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .map(|(dx, dy)| at(xi + dx, yi + dy))
                    .filter(|n| *n > 0.0 && (n - z).abs() > 0.01)
                    .max_by(|a, b| (a - z).abs().total_cmp(&(b - z).abs()));
                if let Some(n) = far_side
                    && fly_roll < self.flying
                {
                    let mixed = zf + fly_mix * (f64::from(n) - zf);
                    depth.put_pixel(x, y, Luma([mixed as f32]));
                }
            }
        }
    }

    /// The second viewpoint sees something nearer than `p` along its line of sight, or `p` lies
    /// outside its image.
    fn shadowed(&self, second_camera: &Camera, second: &DepthImage, p: &Point3<f64>) -> bool {
        let q = second_camera.to_camera(p);
        let Some((u, v)) = second_camera.project_camera(&q) else {
            return true;
        };
        let (u, v) = (u.round(), v.round());
        if u < 0.0 || v < 0.0 || u >= f64::from(second.width()) || v >= f64::from(second.height()) {
            return true;
        }
        let seen = f64::from(second.get_pixel(u as u32, v as u32).0[0]);
        // Nothing nearer than the point itself, within a pixel's rounding on slanted faces.
        seen > 0.0 && q.z > seen + 0.005 + 0.01 * q.z
    }

    fn too_dark(&self, rgb: [u8; 3], roll: f64) -> bool {
        let brightness = rgb.iter().map(|c| f64::from(*c)).sum::<f64>() / 3.0;
        let half = 0.5 * self.dark_level;
        brightness < half
            || brightness < self.dark_level && roll < (self.dark_level - brightness) / half
    }

    fn is_glossy(&self, id: ObjectId) -> bool {
        if id == 0 {
            return self.glossy_shelf;
        }
        // A fixed hash of the id, so an object is glossy in every view of a scene.
        let hash = u64::from(id).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
        (hash as f64 / f64::from(1u32 << 24)) < self.glossy_share
    }

    /// Rounds depth to what the sensor can say: disparity in whole steps, then the unit the
    /// depth is written in.
    pub fn quantise(&self, camera: &Camera, depth: &mut DepthImage) {
        let fb = camera.intrinsics.fx * self.baseline;
        for z in depth.iter_mut().filter(|z| **z > 0.0) {
            let mut v = f64::from(*z);
            if self.disparity_step > 0.0 && fb > 0.0 {
                let steps = (fb / v / self.disparity_step).round().max(1.0);
                v = fb / (steps * self.disparity_step);
            }
            if self.depth_unit > 0.0 {
                v = (v / self.depth_unit).round() * self.depth_unit;
            }
            *z = if v > self.max_range { 0.0 } else { v as f32 };
        }
    }
}

/// The surface normal at a pixel from its four neighbours' points; `None` on a depth edge (a
/// neighbour farther than `jump` along the axis) or at a hole.
fn normal_at(
    point: &impl Fn(i64, i64) -> Option<Point3<f64>>,
    x: i64,
    y: i64,
    jump: f64,
) -> Option<Vector3<f64>> {
    let c = point(x, y)?;
    let [l, r, u, d] = [(-1, 0), (1, 0), (0, -1), (0, 1)].map(|(dx, dy)| point(x + dx, y + dy));
    let (l, r, u, d) = (l?, r?, u?, d?);
    let near = |q: &Point3<f64>| (q.z - c.z).abs() < jump || (q - c).norm() < jump;
    if !(near(&l) && near(&r) && near(&u) && near(&d)) {
        return None;
    }
    (r - l).cross(&(d - u)).try_normalize(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Packaging, render, render_sensor};
    use crate::scene::{OrientedBox, Shelf};

    fn shelf() -> Shelf {
        Shelf {
            width: 0.6,
            depth: 0.4,
            height: 0.4,
        }
    }

    fn one_box() -> Vec<(ObjectId, OrientedBox)> {
        vec![(
            1,
            OrientedBox::axis_aligned(
                Point3::new(0.3, 0.12, 0.075),
                Vector3::new(0.16, 0.12, 0.15),
            ),
        )]
    }

    #[test]
    fn every_profile_has_a_name_the_command_line_reads_back() {
        for s in Sensor::ALL {
            assert_eq!(s.name().parse::<Sensor>(), Ok(s));
        }
        let err = "tof".parse::<Sensor>().unwrap_err();
        assert!(
            err.contains("structured-light") && err.contains("tof"),
            "{err}"
        );
    }

    #[test]
    fn the_second_viewpoint_shadows_the_back_wall_beside_a_box_on_one_side_only() {
        let shelf = shelf();
        let boxes = one_box();
        let camera = Camera::default_for(&shelf, 320, 240);
        let clean = render(&camera, &shelf, &boxes);
        let model = Sensor::StructuredLight.model(1).unwrap();
        let a = model.artefacts.unwrap();
        let second = render(&a.second_view(&camera), &shelf, &boxes).depth;
        let mut depth = clean.depth.clone();
        a.apply(&camera, &mut depth, &second, &clean.masks, &clean.rgb, 1);
        // The box's bounding columns in the middle row; the shadow falls on the background just
        // beside one side of it, on the side away from the projector.
        let row = 160;
        let cols: Vec<u32> = (0..320)
            .filter(|&x| clean.masks.get_pixel(x, row).0[0] == 1)
            .collect();
        let (left, right) = (cols[0], *cols.last().unwrap());
        let hole = |x: u32| depth.get_pixel(x, row).0[0] <= 0.0;
        let left_holes = (left.saturating_sub(12)..left).filter(|&x| hole(x)).count();
        let right_holes = (right + 1..right + 13).filter(|&x| hole(x)).count();
        assert!(left_holes >= 4, "left of the box: {left_holes} holes");
        assert_eq!(right_holes, 0, "right of the box: {right_holes} holes");
    }

    #[test]
    fn depth_is_quantised_through_the_disparity_so_steps_grow_with_distance() {
        let a = Sensor::StructuredLight.model(1).unwrap().artefacts.unwrap();
        let camera = Camera::default_for(&shelf(), 640, 480);
        let levels = |from: f32, to: f32| {
            let n = 400;
            let mut d = DepthImage::from_fn(n, 1, |x, _| {
                Luma([from + (to - from) * x as f32 / (n - 1) as f32])
            });
            a.quantise(&camera, &mut d);
            let mut v: Vec<i64> = d.iter().map(|z| (z * 1e6) as i64).collect();
            v.dedup();
            v.len()
        };
        // Same 50 mm span: far fewer distinct depths at 1.5 m than at 0.5 m.
        let near = levels(0.5, 0.55);
        let far = levels(1.5, 1.55);
        assert!(near > 3 * far, "near {near} levels, far {far}");
    }

    #[test]
    fn dark_print_returns_nothing_and_bright_faces_keep_their_depth() {
        let a = Sensor::ActiveStereo.model(1).unwrap().artefacts.unwrap();
        assert!(a.too_dark([10, 10, 12], 0.99));
        assert!(!a.too_dark([200, 180, 150], 0.0));
    }

    #[test]
    fn a_triangulating_profile_makes_holes_its_noise_alone_does_not_and_is_deterministic() {
        let shelf = shelf();
        let boxes = one_box();
        let camera = Camera::default_for(&shelf, 320, 240);
        let stereo = Sensor::ActiveStereo.model(4).unwrap();
        let noise_only = SensorModel {
            artefacts: None,
            ..stereo
        };
        let a = render_sensor(&camera, &shelf, &boxes, Some(&stereo), Packaging::Printed);
        let b = render_sensor(&camera, &shelf, &boxes, Some(&stereo), Packaging::Printed);
        let plain = render_sensor(
            &camera,
            &shelf,
            &boxes,
            Some(&noise_only),
            Packaging::Printed,
        );
        assert_eq!(a, b);
        let holes = |d: &DepthImage| d.iter().filter(|z| **z <= 0.0).count();
        assert!(
            holes(&a.depth) > holes(&plain.depth) + 500,
            "with artefacts {} holes, noise alone {}",
            holes(&a.depth),
            holes(&plain.depth)
        );
        // Masks and colour are the clean rendering's: the truth does not change with the sensor.
        assert_eq!(a.masks, render(&camera, &shelf, &boxes).masks);
    }
}
