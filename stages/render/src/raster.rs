//! Rasterizing a scene of flat-coloured facets: an orthographic view from a
//! fixed direction, facets drawn far to near (the painter's algorithm, which
//! is exact for the closed, back-face-culled surfaces drawn here up to
//! facets that overlap in depth), shaded by a headlight, filled by tiny-skia.

use polycube_mesh::Vec3;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::error::RenderError;

/// The direction the viewer looks from (towards the scene's centre): above,
/// in front and to the right, so three faces of a box show.
pub fn view_direction() -> Vec3 {
    Vec3::new(0.55, -0.65, 0.52).normalize()
}

/// Facets (polygons, outward-oriented), one colour each.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Each facet's corners, counter-clockwise seen from outside.
    pub facets: Vec<Vec<Vec3>>,
    /// Each facet's colour.
    pub colours: Vec<[u8; 3]>,
    /// Draw facet edges (for hex meshes, whose cells a user wants to see).
    pub edges: bool,
    /// What the scene shows, for errors.
    pub what: String,
}

/// Draws `scene` into a `width` x `height` PNG.
pub fn render_png(scene: &Scene, width: u32, height: u32) -> Result<Vec<u8>, RenderError> {
    if !(1..=8192).contains(&width) || !(1..=8192).contains(&height) {
        return Err(RenderError::Size(width, height));
    }
    if scene.facets.is_empty() {
        return Err(RenderError::Empty(scene.what.clone()));
    }
    let d = view_direction();
    // Screen axes: right and up, perpendicular to the view direction.
    let right = Vec3::z().cross(&d).normalize();
    let up = d.cross(&right);
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(scene.facets.len());
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (i, f) in scene.facets.iter().enumerate() {
        if f.len() < 3 {
            continue;
        }
        for p in f {
            let s = [p.dot(&right), p.dot(&up)];
            for c in 0..2 {
                lo[c] = lo[c].min(s[c]);
                hi[c] = hi[c].max(s[c]);
            }
        }
        let n = normal(f);
        // Back faces of a closed surface are hidden behind front ones.
        if n.dot(&d) <= 0.0 {
            continue;
        }
        let depth = f.iter().map(|p| p.dot(&d)).sum::<f64>() / f.len() as f64;
        order.push((depth, i));
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let margin = 0.05 * width.min(height) as f64;
    let extent = [(hi[0] - lo[0]).max(1e-300), (hi[1] - lo[1]).max(1e-300)];
    let scale =
        ((width as f64 - 2.0 * margin) / extent[0]).min((height as f64 - 2.0 * margin) / extent[1]);
    let offset = [
        0.5 * (width as f64 - scale * extent[0]),
        0.5 * (height as f64 - scale * extent[1]),
    ];
    let screen = |p: &Vec3| {
        (
            (offset[0] + scale * (p.dot(&right) - lo[0])) as f32,
            (height as f64 - offset[1] - scale * (p.dot(&up) - lo[1])) as f32,
        )
    };
    let mut pixmap = Pixmap::new(width, height).ok_or(RenderError::Size(width, height))?;
    pixmap.fill(Color::WHITE);
    let mut fill = Paint {
        anti_alias: false,
        ..Paint::default()
    };
    let mut line = Paint::default();
    line.set_color_rgba8(30, 30, 30, 110);
    let stroke = Stroke {
        width: 0.6,
        ..Stroke::default()
    };
    for &(_, i) in &order {
        let f = &scene.facets[i];
        let mut pb = PathBuilder::new();
        let (x, y) = screen(&f[0]);
        pb.move_to(x, y);
        for p in &f[1..] {
            let (x, y) = screen(p);
            pb.line_to(x, y);
        }
        pb.close();
        let Some(path) = pb.finish() else { continue };
        let shade = 0.35 + 0.65 * normal(f).dot(&d).clamp(0.0, 1.0);
        let [r, g, b] = scene.colours[i].map(|c| (c as f64 * shade).round() as u8);
        fill.set_color_rgba8(r, g, b, 255);
        pixmap.fill_path(&path, &fill, FillRule::Winding, Transform::identity(), None);
        if scene.edges {
            pixmap.stroke_path(&path, &line, &stroke, Transform::identity(), None);
        }
    }
    encode_png(&pixmap).map_err(|e| RenderError::Encode(e.to_string()))
}

/// The pixmap as an 8-bit RGBA PNG, compressed for speed: tiny-skia's own
/// encoder uses the `png` crate's default level, whose deflate took about
/// half of each picture's time (perf on `sphere`'s three pictures), and the
/// pictures are previews written on every run, not archives.
fn encode_png(pixmap: &Pixmap) -> Result<Vec<u8>, png::EncodingError> {
    // PNG stores straight alpha, tiny-skia premultiplied.
    let rgba: Vec<u8> = pixmap
        .pixels()
        .iter()
        .flat_map(|p| {
            let c = p.demultiply();
            [c.red(), c.green(), c.blue(), c.alpha()]
        })
        .collect();
    let mut data = Vec::new();
    let mut encoder = png::Encoder::new(&mut data, pixmap.width(), pixmap.height());
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.write_header()?.write_image_data(&rgba)?;
    Ok(data)
}

/// The unit normal of a planar-ish polygon (Newell's method).
fn normal(f: &[Vec3]) -> Vec3 {
    let mut n = Vec3::zeros();
    for k in 0..f.len() {
        let (a, b) = (f[k], f[(k + 1) % f.len()]);
        n += Vec3::new(
            (a.y - b.y) * (a.z + b.z),
            (a.z - b.z) * (a.x + b.x),
            (a.x - b.x) * (a.y + b.y),
        );
    }
    n / n.norm().max(f64::MIN_POSITIVE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fast_encoding_holds_the_same_pixels_as_tiny_skias_own() {
        // Opaque, translucent and empty pixels: straight alpha must survive.
        let mut pixmap = Pixmap::new(40, 30).unwrap();
        pixmap.fill(Color::from_rgba8(250, 250, 250, 255));
        // A translucent first row, as over no background.
        for p in &mut pixmap.pixels_mut()[..40] {
            *p = tiny_skia::PremultipliedColorU8::from_rgba(40, 20, 60, 120).unwrap();
        }
        let mut paint = Paint::default();
        paint.set_color_rgba8(30, 90, 200, 110);
        let rect = tiny_skia::Rect::from_xywh(5.0, 5.0, 20.0, 12.0).unwrap();
        pixmap.fill_rect(rect, &paint, Transform::identity(), None);
        pixmap.pixels_mut()[0] = tiny_skia::PremultipliedColorU8::TRANSPARENT;
        let ours = Pixmap::decode_png(&encode_png(&pixmap).unwrap()).unwrap();
        let theirs = Pixmap::decode_png(&pixmap.encode_png().unwrap()).unwrap();
        assert_eq!(ours.data(), theirs.data());
        assert!(ours.pixels().iter().any(|p| p.alpha() == 0));
        assert!(ours.pixels().iter().any(|p| p.alpha() == 120));
        assert!(ours.pixels().iter().any(|p| p.alpha() == 255));
    }

    #[test]
    fn a_triangle_facing_the_viewer_is_drawn_and_one_facing_away_is_not() {
        let d = view_direction();
        let right = Vec3::z().cross(&d).normalize();
        let up = d.cross(&right);
        let toward = vec![Vec3::zeros(), right, up];
        let away = vec![Vec3::zeros(), up, right];
        let scene = |f: Vec<Vec3>| Scene {
            facets: vec![f],
            colours: vec![[200, 0, 0]],
            edges: false,
            what: "test".into(),
        };
        let decode = |png: &[u8]| Pixmap::decode_png(png).unwrap();
        let seen = decode(&render_png(&scene(toward), 64, 64).unwrap());
        let red = seen
            .pixels()
            .iter()
            .filter(|p| p.red() > 100 && p.green() < 50)
            .count();
        assert!(red > 500, "{red} red pixels");
        let hidden = decode(&render_png(&scene(away), 64, 64).unwrap());
        assert!(
            hidden
                .pixels()
                .iter()
                .all(|p| p.red() == 255 && p.green() == 255)
        );
        assert!(render_png(&Scene::default(), 64, 64).is_err());
        assert!(render_png(&scene(vec![Vec3::zeros(), right, up]), 0, 64).is_err());
    }
}
