//! What the camera sees of a set of boxes in a shelf: depth, instance masks and a shaded colour
//! image, by rasterising box faces into a z-buffer. Optionally through a depth sensor's profile
//! (`sensor`).
//!
//! Rasterising beats ray casting here by a wide margin: a scene is a few dozen triangles against
//! 300k pixels, so each pixel touches only the few triangles whose screen box covers it.

use image::Luma;
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use std::collections::BTreeMap;

pub mod sensor;

pub use sensor::{Artefacts, Sensor, SensorModel};

use crate::scene::{
    Camera, DepthImage, LabelImage, Object, ObjectId, OrientedBox, PixelBox, RgbImage, Scene,
    Shelf, mask_boxes,
};

/// Barycentric tolerance for pixels on a triangle's edge.
const EDGE_SLACK: f64 = 1e-9;
/// Nearest depth the renderer draws; triangles are clipped against this plane.
const NEAR: f64 = 0.01;

/// A depth-sensor noise model in the form structured-light sensors are usually described by:
/// axial noise grows with the square of the distance, and pixels on depth edges often return
/// nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Standard deviation at zero distance, metres.
    pub sigma_base: f64,
    /// Growth of the standard deviation with squared distance beyond `sigma_reference`, 1/m.
    pub sigma_quadratic: f64,
    /// Distance at which the standard deviation is `sigma_base`, metres.
    pub sigma_reference: f64,
    /// Depth jump to a neighbour (metres) above which a pixel is an edge pixel.
    pub edge_jump: f64,
    /// Chance that an edge pixel returns nothing.
    pub edge_dropout: f64,
    /// Standard deviation of the colour camera's noise, per channel, in 8-bit levels.
    pub colour_sigma: f64,
    pub seed: u64,
}

impl NoiseModel {
    /// Constants of the Kinect-class model of Nguyen et al. (2012):
    /// sigma(z) = 1.2 mm + 1.9 mm/m^2 * (z - 0.4 m)^2.
    pub fn kinect(seed: u64) -> Self {
        Self {
            sigma_base: 0.0012,
            sigma_quadratic: 0.0019,
            sigma_reference: 0.4,
            edge_jump: 0.01,
            edge_dropout: 0.5,
            colour_sigma: 2.0,
            seed,
        }
    }

    pub fn sigma_at(&self, depth: f64) -> f64 {
        let d = depth - self.sigma_reference;
        self.sigma_base + self.sigma_quadratic * d * d
    }

    /// Adds the colour camera's noise in place; deterministic for the model's seed, and drawn
    /// apart from the depth's, so the depth noise is the same with or without it.
    pub fn apply_colour(&self, rgb: &mut RgbImage) {
        if self.colour_sigma <= 0.0 {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0xC010_0125);
        let noise = Normal::new(0.0, self.colour_sigma).expect("sigma is positive");
        for channel in rgb.iter_mut() {
            let v = f64::from(*channel) + noise.sample(&mut rng);
            *channel = v.round().clamp(0.0, 255.0) as u8;
        }
    }

    /// Adds noise in place; deterministic for the model's seed.
    pub fn apply(&self, depth: &mut DepthImage) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let (w, h) = depth.dimensions();
        let clean = depth.clone();
        let at = |x: i64, y: i64| -> f32 {
            if x < 0 || y < 0 || x >= i64::from(w) || y >= i64::from(h) {
                0.0
            } else {
                clean.get_pixel(x as u32, y as u32).0[0]
            }
        };
        let unit = Normal::new(0.0, 1.0).expect("unit normal is valid");
        for y in 0..h {
            for x in 0..w {
                let z = clean.get_pixel(x, y).0[0];
                // Draw both numbers for every pixel so the noise field does not depend on content.
                let drop_roll: f64 = rng.random();
                let gauss: f64 = unit.sample(&mut rng);
                if z <= 0.0 {
                    continue;
                }
                let (xi, yi) = (i64::from(x), i64::from(y));
                let edge = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|(dx, dy)| (at(xi + dx, yi + dy) - z).abs() as f64 > self.edge_jump);
                let out = if edge && drop_roll < self.edge_dropout {
                    0.0
                } else {
                    (f64::from(z) + gauss * self.sigma_at(f64::from(z))).max(0.0) as f32
                };
                depth.put_pixel(x, y, Luma([out]));
            }
        }
    }
}

/// The three images of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendering {
    pub depth: DepthImage,
    pub masks: LabelImage,
    pub rgb: RgbImage,
}

/// How the goods' faces look in the colour image (depth and masks do not change).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Packaging {
    /// One flat colour per object: every colour edge is an object's edge.
    #[default]
    Plain,
    /// Printed packaging: over the object's own colour each face carries a band across it, a
    /// round logo and lines of dark text, as retail goods do, so colour edges also run inside
    /// faces, some of them straight across a whole face like the seam between two boxes.
    Printed,
}

impl Packaging {
    pub const ALL: [Packaging; 2] = [Packaging::Plain, Packaging::Printed];

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Packaging::Plain => "plain",
            Packaging::Printed => "printed",
        }
    }
}

impl std::str::FromStr for Packaging {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown packaging '{s}' (expected plain or printed)"))
    }
}

/// A planar quad with what the renderer needs to shade it.
struct Quad {
    corners: [Point3<f64>; 4],
    id: ObjectId,
    colour: [f64; 3],
    /// Cull faces turned away from the camera (closed boxes); the shelf's walls are open.
    cull: bool,
    print: Option<Print>,
}

/// What is printed on one face, in metres from its first corner: `s` along the edge to the
/// second corner, `t` along the edge to the fourth.
#[derive(Debug, Clone, PartialEq)]
struct Print {
    /// A band across the whole face, between two values of t.
    band: (std::ops::Range<f64>, [f64; 3]),
    /// A disc: centre (s, t) and radius.
    logo: ((f64, f64), f64, [f64; 3]),
    /// Lines of text, as dark rectangles: a range of s and one of t each.
    text: Vec<(std::ops::Range<f64>, std::ops::Range<f64>)>,
}

impl Print {
    /// A face's print, drawn from the object's id and the face's index so that a scene renders
    /// the same every time.
    fn draw(id: ObjectId, face: usize, (width, height): (f64, f64)) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(0x9817_ED00 ^ (u64::from(id) << 8) ^ face as u64);
        let hue = |rng: &mut ChaCha8Rng| rng.random_range(0.0..360.0);
        let band_height = height * rng.random_range(0.15..0.35);
        let band_start = rng.random_range(0.0..(height - band_height).max(1e-9));
        // Light bands (white-ish labels) and saturated ones both occur.
        let band_colour = if rng.random_bool(0.4) {
            [0.93, 0.93, 0.90]
        } else {
            hsv_to_rgb(hue(&mut rng), 0.7, 0.9)
        };
        let radius = width.min(height) * rng.random_range(0.12..0.3);
        let centre = (
            rng.random_range(radius..(width - radius).max(radius + 1e-9)),
            rng.random_range(radius..(height - radius).max(radius + 1e-9)),
        );
        let logo = (centre, radius, hsv_to_rgb(hue(&mut rng), 0.8, 0.85));
        let lines = rng.random_range(2..6);
        let line_height = 0.006;
        let text = (0..lines)
            .map(|k| {
                let s0 = width * rng.random_range(0.08..0.3);
                let s1 = (s0 + width * rng.random_range(0.2..0.6)).min(width * 0.95);
                let t0 = height * 0.08 + f64::from(k) * 2.2 * line_height;
                (s0..s1, t0..t0 + line_height)
            })
            .collect();
        Self {
            band: (band_start..band_start + band_height, band_colour),
            logo,
            text,
        }
    }

    /// Colour at face coordinates (s, t); the object's own colour where nothing is printed.
    fn colour_at(&self, s: f64, t: f64, base: [f64; 3]) -> [f64; 3] {
        const INK: [f64; 3] = [0.12, 0.12, 0.14];
        if self
            .text
            .iter()
            .any(|(along, across)| along.contains(&s) && across.contains(&t))
        {
            return INK;
        }
        let ((cs, ct), radius, logo) = self.logo;
        if (s - cs).hypot(t - ct) < radius {
            return logo;
        }
        let (across, band) = &self.band;
        if across.contains(&t) {
            return *band;
        }
        base
    }
}

/// Renders boxes (with their ids) inside a shelf. The shelf's floor, back wall, side walls and top
/// show in depth and colour with id 0.
pub fn render(camera: &Camera, shelf: &Shelf, boxes: &[(ObjectId, OrientedBox)]) -> Rendering {
    render_packaged(camera, shelf, boxes, Packaging::Plain)
}

/// [`render`] with the goods' faces coloured as `packaging` says.
pub fn render_packaged(
    camera: &Camera,
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
    packaging: Packaging,
) -> Rendering {
    let mut target = Target::new(camera.width, camera.height);
    for quad in shelf_quads(shelf)
        .iter()
        .chain(&box_quads(boxes, packaging))
    {
        draw_quad(&mut target, camera, quad);
    }
    target.finish()
}

/// Renders and then passes the images through a sensor's profile.
pub fn render_noisy(
    camera: &Camera,
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
    sensor: Option<&SensorModel>,
) -> Rendering {
    render_sensor(camera, shelf, boxes, sensor, Packaging::Plain)
}

/// [`render_noisy`] with the goods' faces coloured as `packaging` says. Masks stay the clean
/// rendering's: they are the truth the sensor's depth is scored against.
pub fn render_sensor(
    camera: &Camera,
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
    sensor: Option<&SensorModel>,
    packaging: Packaging,
) -> Rendering {
    let mut r = render_packaged(camera, shelf, boxes, packaging);
    let Some(model) = sensor else {
        return r;
    };
    if let Some(a) = &model.artefacts {
        // Only its depth is looked at, which packaging does not change.
        let second = render(&a.second_view(camera), shelf, boxes).depth;
        a.apply(
            camera,
            &mut r.depth,
            &second,
            &r.masks,
            &r.rgb,
            model.seed(),
        );
    }
    model.noise.apply(&mut r.depth);
    if let Some(a) = &model.artefacts {
        a.quantise(camera, &mut r.depth);
    }
    model.noise.apply_colour(&mut r.rgb);
    r
}

/// A stable, well-spread colour for an object id (golden-angle hues).
pub fn object_colour(id: ObjectId) -> [f64; 3] {
    let hue = (f64::from(id) * 137.507_764).rem_euclid(360.0);
    hsv_to_rgb(hue, 0.55, 0.95)
}

fn hsv_to_rgb(h: f64, s: f64, v: f64) -> [f64; 3] {
    let c = v * s;
    let x = c * (1.0 - ((h / 60.0).rem_euclid(2.0) - 1.0).abs());
    let m = v - c;
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [r + m, g + m, b + m]
}

fn box_quads(boxes: &[(ObjectId, OrientedBox)], packaging: Packaging) -> Vec<Quad> {
    // Corner index bits: 1 = +x, 2 = +y, 4 = +z (see OrientedBox::corners). Each face is listed
    // so that (c1 - c0) x (c2 - c0) points out of the box.
    const FACES: [[usize; 4]; 6] = [
        [4, 6, 2, 0], // -x
        [3, 7, 5, 1], // +x
        [1, 5, 4, 0], // -y
        [6, 7, 3, 2], // +y
        [2, 3, 1, 0], // -z
        [5, 7, 6, 4], // +z
    ];
    let mut quads = Vec::with_capacity(boxes.len() * 6);
    for (id, b) in boxes {
        let c = b.corners();
        for (index, face) in FACES.iter().enumerate() {
            let corners = face.map(|i| c[i]);
            let colour = object_colour(*id);
            let size = (
                (corners[1] - corners[0]).norm(),
                (corners[3] - corners[0]).norm(),
            );
            quads.push(Quad {
                corners,
                id: *id,
                colour,
                cull: true,
                print: (packaging == Packaging::Printed).then(|| Print::draw(*id, index, size)),
            });
        }
    }
    quads
}

fn shelf_quads(shelf: &Shelf) -> [Quad; 5] {
    let (w, d, h) = (shelf.width, shelf.depth, shelf.height);
    let p = Point3::new;
    let grey = [0.62, 0.60, 0.56];
    let wall = |corners| Quad {
        corners,
        id: 0,
        colour: grey,
        cull: false,
        print: None,
    };
    [
        wall([
            p(0.0, 0.0, 0.0),
            p(w, 0.0, 0.0),
            p(w, d, 0.0),
            p(0.0, d, 0.0),
        ]),
        wall([p(0.0, d, 0.0), p(w, d, 0.0), p(w, d, h), p(0.0, d, h)]),
        wall([
            p(0.0, 0.0, 0.0),
            p(0.0, d, 0.0),
            p(0.0, d, h),
            p(0.0, 0.0, h),
        ]),
        wall([p(w, 0.0, 0.0), p(w, d, 0.0), p(w, d, h), p(w, 0.0, h)]),
        wall([p(0.0, 0.0, h), p(w, 0.0, h), p(w, d, h), p(0.0, d, h)]),
    ]
}

struct Target {
    width: u32,
    height: u32,
    depth: Vec<f32>,
    ids: Vec<u16>,
    rgb: Vec<[u8; 3]>,
}

impl Target {
    fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            depth: vec![f32::INFINITY; n],
            ids: vec![0; n],
            rgb: vec![[0, 0, 0]; n],
        }
    }

    fn finish(self) -> Rendering {
        let (w, h) = (self.width, self.height);
        let depth = self
            .depth
            .into_iter()
            .map(|d| if d.is_finite() { d } else { 0.0 })
            .collect();
        let rgb = self.rgb.into_iter().flatten().collect();
        Rendering {
            depth: DepthImage::from_raw(w, h, depth).expect("sized by construction"),
            masks: LabelImage::from_raw(w, h, self.ids).expect("sized by construction"),
            rgb: RgbImage::from_raw(w, h, rgb).expect("sized by construction"),
        }
    }
}

fn draw_quad(target: &mut Target, camera: &Camera, quad: &Quad) {
    let cam: Vec<Point3<f64>> = quad.corners.iter().map(|c| camera.to_camera(c)).collect();
    let normal = (cam[1] - cam[0]).cross(&(cam[2] - cam[0]));
    let Some(normal) = normal.try_normalize(1e-15) else {
        return;
    };
    // In the camera frame the eye sits at the origin.
    let facing = normal.dot(&cam[0].coords);
    if quad.cull && facing >= 0.0 {
        return;
    }
    // Lambert shading against a head light, so faces turned away from the camera are darker.
    let view = cam[0].coords.normalize();
    let shade = 0.35 + 0.65 * normal.dot(&view).abs();
    let paint = Paint {
        shade,
        flat: shaded(quad.colour, shade),
        printed: quad.print.as_ref().map(|print| {
            let c = &quad.corners;
            PrintedFace {
                print,
                origin: c[0],
                along_s: (c[1] - c[0]).normalize(),
                along_t: (c[3] - c[0]).normalize(),
                base: quad.colour,
            }
        }),
    };
    for tri in [[cam[0], cam[1], cam[2]], [cam[0], cam[2], cam[3]]] {
        for clipped in clip_near(tri) {
            draw_triangle(target, camera, &clipped, quad.id, &paint);
        }
    }
}

fn shaded(colour: [f64; 3], shade: f64) -> [u8; 3] {
    colour.map(|c| (c * shade * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// How one quad's pixels are coloured.
struct Paint<'a> {
    shade: f64,
    flat: [u8; 3],
    printed: Option<PrintedFace<'a>>,
}

struct PrintedFace<'a> {
    print: &'a Print,
    origin: Point3<f64>,
    along_s: nalgebra::Vector3<f64>,
    along_t: nalgebra::Vector3<f64>,
    base: [f64; 3],
}

impl Paint<'_> {
    /// The colour at pixel (x, y), where the quad lies at optical-axis depth `z`.
    fn at(&self, camera: &Camera, x: f64, y: f64, z: f64) -> [u8; 3] {
        let Some(face) = &self.printed else {
            return self.flat;
        };
        let p = camera.unproject(x, y, z) - face.origin;
        let colour = face
            .print
            .colour_at(p.dot(&face.along_s), p.dot(&face.along_t), face.base);
        shaded(colour, self.shade)
    }
}

/// Clips a camera-frame triangle against the near plane; gives zero, one or two triangles.
fn clip_near(tri: [Point3<f64>; 3]) -> Vec<[Point3<f64>; 3]> {
    let inside = |p: &Point3<f64>| p.z >= NEAR;
    if tri.iter().all(inside) {
        return vec![tri];
    }
    let mut poly: Vec<Point3<f64>> = Vec::with_capacity(4);
    for i in 0..3 {
        let (a, b) = (tri[i], tri[(i + 1) % 3]);
        if inside(&a) {
            poly.push(a);
        }
        if inside(&a) != inside(&b) {
            let t = (NEAR - a.z) / (b.z - a.z);
            poly.push(a + (b - a) * t);
        }
    }
    (1..poly.len().saturating_sub(1))
        .map(|i| [poly[0], poly[i], poly[i + 1]])
        .collect()
}

fn draw_triangle(
    target: &mut Target,
    camera: &Camera,
    tri: &[Point3<f64>; 3],
    id: ObjectId,
    paint: &Paint,
) {
    let mut screen = [(0.0, 0.0); 3];
    for (s, p) in screen.iter_mut().zip(tri) {
        match camera.project_camera(p) {
            Some(uv) => *s = uv,
            None => return,
        }
    }
    let inv_z = tri.map(|p| 1.0 / p.z);
    let [(x0, y0), (x1, y1), (x2, y2)] = screen;
    let area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    if area.abs() < 1e-12 {
        return;
    }
    let (w, h) = (f64::from(target.width), f64::from(target.height));
    let min_x = x0.min(x1).min(x2).ceil().max(0.0);
    let max_x = x0.max(x1).max(x2).floor().min(w - 1.0);
    let min_y = y0.min(y1).min(y2).ceil().max(0.0);
    let max_y = y0.max(y1).max(y2).floor().min(h - 1.0);
    if min_x > max_x || min_y > max_y {
        return;
    }
    let inv_area = 1.0 / area;
    for py in (min_y as u32)..=(max_y as u32) {
        let y = f64::from(py);
        for px in (min_x as u32)..=(max_x as u32) {
            let x = f64::from(px);
            // Barycentric weights. The small slack closes cracks along the diagonal shared by a
            // quad's two triangles; where both cover a pixel the z-test picks one.
            let b0 = ((x1 - x) * (y2 - y) - (x2 - x) * (y1 - y)) * inv_area;
            let b1 = ((x2 - x) * (y0 - y) - (x0 - x) * (y2 - y)) * inv_area;
            let b2 = 1.0 - b0 - b1;
            if b0 < -EDGE_SLACK || b1 < -EDGE_SLACK || b2 < -EDGE_SLACK {
                continue;
            }
            // 1/z is affine in screen space, z itself is not.
            let z_exact = 1.0 / (b0 * inv_z[0] + b1 * inv_z[1] + b2 * inv_z[2]);
            let z = z_exact as f32;
            let i = py as usize * target.width as usize + px as usize;
            if z < target.depth[i] {
                target.depth[i] = z;
                target.ids[i] = id;
                target.rgb[i] = paint.at(camera, x, y, z_exact);
            }
        }
    }
}

/// A reference renderer that casts one ray per pixel with parry: slow and simple, kept to check
/// the rasteriser against and as its peer in benchmarks. Returns depth and instance masks.
pub fn raycast(
    camera: &Camera,
    shelf: &Shelf,
    boxes: &[(ObjectId, OrientedBox)],
) -> (DepthImage, LabelImage) {
    use nalgebra::{Isometry3, Vector3};
    use parry3d::query::{Ray, RayCast};
    use parry3d::shape::Cuboid;

    // Shelf surfaces as slabs too thin to show their edges, each with its inner face on the
    // interior's boundary.
    const SKIN: f64 = 1e-5;
    let (w, d, h) = (shelf.width, shelf.depth, shelf.height);
    let slab = |lo: Vector3<f64>, hi: Vector3<f64>| {
        OrientedBox::axis_aligned(Point3::from((lo + hi) * 0.5), hi - lo)
    };
    let walls = [
        slab(Vector3::new(0.0, 0.0, -SKIN), Vector3::new(w, d, 0.0)),
        slab(Vector3::new(0.0, d, 0.0), Vector3::new(w, d + SKIN, h)),
        slab(Vector3::new(-SKIN, 0.0, 0.0), Vector3::new(0.0, d, h)),
        slab(Vector3::new(w, 0.0, 0.0), Vector3::new(w + SKIN, d, h)),
        slab(Vector3::new(0.0, 0.0, h), Vector3::new(w, d, h + SKIN)),
    ];
    let world_to_camera = camera.pose.inverse();
    let shapes: Vec<(ObjectId, Isometry3<f32>, Cuboid)> = walls
        .iter()
        .map(|b| (0, b))
        .chain(boxes.iter().map(|(id, b)| (*id, b)))
        .map(|(id, b)| (id, b.pose_f32(&world_to_camera), b.cuboid()))
        .collect();
    let k = &camera.intrinsics;
    let mut depth = DepthImage::new(camera.width, camera.height);
    let mut masks = LabelImage::new(camera.width, camera.height);
    for v in 0..camera.height {
        for u in 0..camera.width {
            // With a unit z component, the time of impact is the optical-axis depth.
            let dir = nalgebra::Vector3::new(
                ((f64::from(u) - k.cx) / k.fx) as f32,
                ((f64::from(v) - k.cy) / k.fy) as f32,
                1.0,
            );
            let ray = Ray::new(nalgebra::Point3::origin(), dir);
            let mut best: Option<(f32, ObjectId)> = None;
            for (id, pose, shape) in &shapes {
                if let Some(t) = shape.cast_ray(pose, &ray, f32::MAX, false)
                    && best.is_none_or(|(bt, _)| t < bt)
                {
                    best = Some((t, *id));
                }
            }
            if let Some((t, id)) = best {
                depth.put_pixel(u, v, Luma([t]));
                masks.put_pixel(u, v, Luma([id]));
            }
        }
    }
    (depth, masks)
}

/// The scene as the camera would see it with its objects at `boxes`: same camera, shelf, labels
/// and metadata, new depth, masks and colour, no ground truth (it belonged to the old state).
/// Objects missing from `boxes` are gone; an object hidden from view keeps an empty 2D box.
pub fn render_state(template: &Scene, boxes: &[(ObjectId, OrientedBox)]) -> Scene {
    let view = render(&template.camera, &template.shelf, boxes);
    let bboxes = mask_boxes(&view.masks);
    let placed: BTreeMap<ObjectId, OrientedBox> = boxes.iter().copied().collect();
    let objects = template
        .objects
        .iter()
        .filter_map(|o| {
            placed.get(&o.id).map(|b| Object {
                id: o.id,
                label: o.label.clone(),
                bbox: bboxes.get(&o.id).copied().unwrap_or(PixelBox {
                    x: 0,
                    y: 0,
                    width: 0,
                    height: 0,
                }),
                box3d: Some(*b),
            })
        })
        .collect();
    Scene {
        camera: template.camera,
        shelf: template.shelf,
        depth: view.depth,
        masks: view.masks,
        rgb: Some(view.rgb),
        objects,
        support: Vec::new(),
        metadata: template.metadata.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{mask_areas, mask_boxes};
    use nalgebra::Vector3;

    fn cube_at(x: f64, y: f64, z: f64, s: f64) -> OrientedBox {
        OrientedBox::axis_aligned(Point3::new(x, y, z), Vector3::new(s, s, s))
    }

    #[test]
    fn a_box_in_front_shows_its_front_face_depth() {
        let shelf = Shelf::default();
        let cam = Camera::default_for(&shelf, 640, 480);
        let b = cube_at(0.165, 0.1, 0.165, 0.1);
        let r = render(&cam, &shelf, &[(7, b)]);
        // The image centre looks at the front face, which lies 0.05 m before the box centre.
        let centre = r.depth.get_pixel(320, 240).0[0];
        let expected = (0.1 - 0.05 + 0.40) as f32;
        assert!((centre - expected).abs() < 1e-5, "{centre} vs {expected}");
        assert_eq!(r.masks.get_pixel(320, 240).0[0], 7);
        // The front face projects to a square of side f * 0.1 / 0.45 pixels.
        let bb = mask_boxes(&r.masks)[&7];
        let side = cam.intrinsics.fx * 0.1 / 0.45;
        assert!(
            (f64::from(bb.width) - side).abs() <= 2.0,
            "{bb:?} vs {side}"
        );
        // The back wall is seen around the box, at the shelf's depth.
        let wall = r.depth.get_pixel(320, 150).0[0];
        assert!((wall - 0.68).abs() < 1e-4, "{wall}");
        assert_eq!(r.masks.get_pixel(320, 150).0[0], 0);
    }

    #[test]
    fn printed_packaging_prints_inside_faces_and_leaves_depth_alone() {
        let shelf = Shelf::default();
        let cam = Camera::default_for(&shelf, 320, 240);
        let boxes = [
            (3, cube_at(0.12, 0.1, 0.08, 0.12)),
            (4, cube_at(0.22, 0.15, 0.2, 0.1)),
        ];
        let plain = render(&cam, &shelf, &boxes);
        let printed = render_packaged(&cam, &shelf, &boxes, Packaging::Printed);
        assert_eq!(plain.depth, printed.depth);
        assert_eq!(plain.masks, printed.masks);
        assert_eq!(
            printed,
            render_packaged(&cam, &shelf, &boxes, Packaging::Printed)
        );
        let colours = |r: &Rendering, id: ObjectId| {
            let mut seen = std::collections::BTreeSet::new();
            for (c, m) in r.rgb.pixels().zip(r.masks.pixels()) {
                if m.0[0] == id {
                    seen.insert(c.0);
                }
            }
            seen
        };
        for (id, _) in &boxes {
            // Plain: one colour per visible face (shading differs between faces).
            assert!(
                colours(&plain, *id).len() <= 3,
                "{:?}",
                colours(&plain, *id)
            );
            // Printed: the object's own colour is still there, with band, logo and ink.
            let printed_colours = colours(&printed, *id);
            assert!(printed_colours.len() >= 4, "{printed_colours:?}");
            let own = colours(&plain, *id);
            assert!(own.iter().any(|c| printed_colours.contains(c)));
        }
        // The shelf is never printed on.
        for ((p, q), m) in plain
            .rgb
            .pixels()
            .zip(printed.rgb.pixels())
            .zip(plain.masks.pixels())
        {
            if m.0[0] == 0 {
                assert_eq!(p, q);
            }
        }
        assert_eq!("printed".parse::<Packaging>(), Ok(Packaging::Printed));
        assert!(
            "glossy"
                .parse::<Packaging>()
                .unwrap_err()
                .contains("glossy")
        );
    }

    #[test]
    fn nearer_boxes_hide_farther_ones() {
        let shelf = Shelf::default();
        let cam = Camera::default_for(&shelf, 320, 240);
        let front = cube_at(0.165, 0.06, 0.165, 0.1);
        let back = cube_at(0.165, 0.2, 0.165, 0.05);
        let r = render(&cam, &shelf, &[(2, back), (1, front)]);
        let areas = mask_areas(&r.masks);
        assert!(areas.contains_key(&1));
        assert!(
            !areas.contains_key(&2),
            "a smaller box right behind is hidden"
        );
    }

    #[test]
    fn noise_is_deterministic_and_bounded() {
        let shelf = Shelf::default();
        let cam = Camera::default_for(&shelf, 160, 120);
        let b = cube_at(0.165, 0.1, 0.165, 0.1);
        let clean = render(&cam, &shelf, &[(1, b)]);
        let model = SensorModel::kinect(3);
        let a = render_noisy(&cam, &shelf, &[(1, b)], Some(&model));
        let again = render_noisy(&cam, &shelf, &[(1, b)], Some(&model));
        assert_eq!(a.depth, again.depth);
        let mut dropped = 0;
        let mut total_err = 0.0;
        let mut n = 0;
        for (c, d) in clean.depth.pixels().zip(a.depth.pixels()) {
            if c.0[0] > 0.0 && d.0[0] == 0.0 {
                dropped += 1;
            } else if c.0[0] > 0.0 {
                total_err += f64::from((d.0[0] - c.0[0]).abs());
                n += 1;
            }
        }
        assert!(dropped > 0, "edge pixels drop out");
        let mean_abs = total_err / f64::from(n);
        // Mean absolute error of a Gaussian is sigma * 0.8; sigma is 1.2 to 1.3 mm here.
        assert!(mean_abs > 0.0007 && mean_abs < 0.0013, "{mean_abs}");
    }

    #[test]
    fn rasteriser_agrees_with_ray_casting() {
        let shelf = Shelf::default();
        let cam = Camera::default_for(&shelf, 160, 120);
        let boxes = [
            (1, cube_at(0.1, 0.1, 0.05, 0.1)),
            (
                2,
                OrientedBox::new(
                    Point3::new(0.22, 0.15, 0.12),
                    Vector3::new(0.12, 0.06, 0.04),
                    crate::scene::rotation_from_euler_xyz_degrees([10.0, 25.0, -30.0]),
                ),
            ),
            (3, cube_at(0.25, 0.08, 0.035, 0.07)),
        ];
        let raster = render(&cam, &shelf, &boxes);
        let (depth, masks) = raycast(&cam, &shelf, &boxes);
        let total = masks.len();
        let same_id = masks
            .pixels()
            .zip(raster.masks.pixels())
            .filter(|(a, b)| a == b)
            .count();
        // Only pixels whose centre lies on an edge may differ.
        assert!(
            same_id * 1000 >= total * 995,
            "{same_id} of {total} ids agree"
        );
        for ((a, b), (ia, ib)) in depth
            .pixels()
            .zip(raster.depth.pixels())
            .zip(masks.pixels().zip(raster.masks.pixels()))
        {
            if ia == ib && a.0[0] > 0.0 {
                assert!((a.0[0] - b.0[0]).abs() < 1e-4, "{} vs {}", a.0[0], b.0[0]);
            }
        }
    }

    #[test]
    fn clipping_keeps_the_part_in_front() {
        let tri = [
            Point3::new(0.0, 0.0, -1.0),
            Point3::new(1.0, 0.0, 1.0),
            Point3::new(-1.0, 0.0, 1.0),
        ];
        let out = clip_near(tri);
        assert_eq!(out.len(), 2);
        assert!(out.iter().flatten().all(|p| p.z >= NEAR - 1e-12));
    }
}
