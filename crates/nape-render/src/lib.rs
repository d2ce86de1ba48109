//! Headless software rendering for nape's reports: a z-buffer triangle rasterizer.
//!
//! A [`Camera`] (orthographic or perspective, looking from an eye at a target) maps world
//! points (metres) to pixels; a [`Canvas`] holds a colour and a depth buffer and draws
//! triangle meshes with a [`Material`]: a colour, an opacity and an optional cut-away
//! [`Plane`]. Shading is two-sided Lambert under a headlight (the light comes from the eye)
//! plus an ambient term, interpolated from vertex normals. Opaque meshes write depth;
//! transparent ones are blended over what is in front of them without writing depth, so draw
//! opaque meshes first. Pixel centres are at `(x + 0.5, y + 0.5)`; a pixel is covered when
//! its centre is inside the triangle or on a left/top edge. [`Image::encode_png`] writes
//! PNG. Pure: no file IO.

use std::io::Cursor;

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A camera or canvas that cannot be used (zero size, degenerate view).
    #[error("invalid view: {0}")]
    View(String),
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {vertex}, but the mesh has {vertices}")]
    Index {
        /// Triangle index.
        triangle: usize,
        /// The missing vertex.
        vertex: u32,
        /// Vertices in the mesh.
        vertices: usize,
    },
    /// PNG encoding failed.
    #[error("PNG encoding: {0}")]
    Png(#[from] png::EncodingError),
    /// Blitting outside the destination.
    #[error("cannot place a {w}x{h} image at ({x}, {y}) in a {dw}x{dh} image")]
    Blit {
        /// Source width.
        w: u32,
        /// Source height.
        h: u32,
        /// Destination x.
        x: u32,
        /// Destination y.
        y: u32,
        /// Destination width.
        dw: u32,
        /// Destination height.
        dh: u32,
    },
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: V3) -> Option<V3> {
    let n = norm(a);
    (n > 0.0 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// How the camera projects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel projection; the view is `height` world units tall.
    Orthographic {
        /// Height of the view, m.
        height: f64,
    },
    /// Central projection with this vertical field of view, radians.
    Perspective {
        /// Vertical field of view, radians.
        fov_y: f64,
    },
}

/// A camera: eye, orthonormal view frame, projection and image size.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    eye: V3,
    /// Unit vectors: right, up, forward (from the eye towards the target).
    right: V3,
    up: V3,
    forward: V3,
    projection: Projection,
    width: u32,
    height: u32,
}

impl Camera {
    /// A camera at `eye` looking at `target`, `up` giving the image's vertical.
    pub fn look_at(
        eye: V3,
        target: V3,
        up: V3,
        projection: Projection,
        width: u32,
        height: u32,
    ) -> Result<Camera, RenderError> {
        if width == 0 || height == 0 {
            return Err(RenderError::View(format!("image size {width}x{height}")));
        }
        let forward = unit(sub(target, eye))
            .ok_or_else(|| RenderError::View("the eye is at the target".into()))?;
        let right = unit(cross(forward, up))
            .ok_or_else(|| RenderError::View("`up` is parallel to the view direction".into()))?;
        let up = cross(right, forward);
        let ok = match projection {
            Projection::Orthographic { height } => height > 0.0 && height.is_finite(),
            Projection::Perspective { fov_y } => fov_y > 0.0 && fov_y < std::f64::consts::PI,
        };
        if !ok {
            return Err(RenderError::View(format!("projection {projection:?}")));
        }
        Ok(Camera {
            eye,
            right,
            up,
            forward,
            projection,
            width,
            height,
        })
    }

    /// An orthographic camera looking along `direction` that frames the box `[lo, hi]` with
    /// a `margin` (a fraction of the box's extent on each side).
    pub fn frame_box(
        lo: V3,
        hi: V3,
        direction: V3,
        up: V3,
        margin: f64,
        width: u32,
        height: u32,
    ) -> Result<Camera, RenderError> {
        let dir = unit(direction).ok_or_else(|| RenderError::View("zero direction".into()))?;
        let right = unit(cross(dir, up))
            .ok_or_else(|| RenderError::View("`up` is parallel to the view direction".into()))?;
        let true_up = cross(right, dir);
        let centre = [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ];
        // Extent of the box's corners across the view.
        let (mut w, mut h, mut d) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..8 {
            let c = [
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ];
            let r = sub(c, centre);
            w = w.max(dot(r, right).abs());
            h = h.max(dot(r, true_up).abs());
            d = d.max(dot(r, dir).abs());
        }
        let aspect = f64::from(width) / f64::from(height);
        let view_h = 2.0 * (1.0 + 2.0 * margin) * h.max(w / aspect);
        let view_h = if view_h > 0.0 { view_h } else { 1.0 };
        let back = 2.0 * d + view_h;
        let eye = [
            centre[0] - dir[0] * back,
            centre[1] - dir[1] * back,
            centre[2] - dir[2] * back,
        ];
        Camera::look_at(
            eye,
            centre,
            true_up,
            Projection::Orthographic { height: view_h },
            width,
            height,
        )
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The unit vector from the eye towards the target.
    pub fn forward(&self) -> V3 {
        self.forward
    }

    /// A world point in pixels (x right, y down) and its depth along the view (larger is
    /// further), or `None` behind a perspective eye.
    pub fn project(&self, p: V3) -> Option<[f64; 3]> {
        let r = sub(p, self.eye);
        let (x, y, z) = (dot(r, self.right), dot(r, self.up), dot(r, self.forward));
        let half_h = f64::from(self.height) / 2.0;
        let half_w = f64::from(self.width) / 2.0;
        let scale = match self.projection {
            Projection::Orthographic { height } => f64::from(self.height) / height,
            Projection::Perspective { fov_y } => {
                if z <= 1e-9 {
                    return None;
                }
                half_h / ((fov_y / 2.0).tan() * z)
            }
        };
        Some([half_w + x * scale, half_h - y * scale, z])
    }
}

/// An RGBA image, row-major from the top-left pixel, 8 bits per channel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
}

impl Image {
    /// An image filled with one colour.
    pub fn new(width: u32, height: u32, fill: [u8; 4]) -> Image {
        let n = width as usize * height as usize;
        Image {
            width,
            height,
            rgba: fill.iter().copied().cycle().take(n * 4).collect(),
        }
    }

    /// An image from RGB bytes (`width × height × 3`), opaque; `None` when the length does
    /// not match.
    pub fn from_rgb(width: u32, height: u32, rgb: &[u8]) -> Option<Image> {
        if rgb.len() != width as usize * height as usize * 3 {
            return None;
        }
        let rgba = rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        Some(Image {
            width,
            height,
            rgba,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The pixel at (x, y), `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 4]> {
        (x < self.width && y < self.height).then(|| {
            let i = (y as usize * self.width as usize + x as usize) * 4;
            [
                self.rgba[i],
                self.rgba[i + 1],
                self.rgba[i + 2],
                self.rgba[i + 3],
            ]
        })
    }

    /// Copies `src` with its top-left corner at (x, y).
    pub fn blit(&mut self, src: &Image, x: u32, y: u32) -> Result<(), RenderError> {
        if u64::from(x) + u64::from(src.width) > u64::from(self.width)
            || u64::from(y) + u64::from(src.height) > u64::from(self.height)
        {
            return Err(RenderError::Blit {
                w: src.width,
                h: src.height,
                x,
                y,
                dw: self.width,
                dh: self.height,
            });
        }
        let row = src.width as usize * 4;
        for r in 0..src.height as usize {
            let d = ((y as usize + r) * self.width as usize + x as usize) * 4;
            self.rgba[d..d + row].copy_from_slice(&src.rgba[r * row..(r + 1) * row]);
        }
        Ok(())
    }

    /// The image as a PNG file (8-bit RGBA).
    pub fn encode_png(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(Cursor::new(&mut out), self.width, self.height);
            enc.set_color(png::ColorType::Rgba);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.rgba)?;
            w.finish()?;
        }
        Ok(out)
    }
}

/// A plane `normal · x = offset`; a cut-away keeps the points with `normal · x <= offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Normal (need not be unit).
    pub normal: V3,
    /// Offset along the normal.
    pub offset: f64,
}

/// How a mesh is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Base colour, sRGB.
    pub colour: [u8; 3],
    /// 1 opaque (writes depth); below 1 blended over the image without writing depth.
    pub opacity: f32,
    /// Cut-away: fragments on the far side of the plane are not drawn.
    pub clip: Option<Plane>,
}

impl Material {
    /// An opaque material of this colour.
    pub fn opaque(colour: [u8; 3]) -> Material {
        Material {
            colour,
            opacity: 1.0,
            clip: None,
        }
    }
}

/// A triangle mesh to draw: world positions (m) and vertex-index triples.
#[derive(Clone, Copy, Debug)]
pub struct Mesh<'a> {
    /// Vertex positions.
    pub positions: &'a [V3],
    /// Triangles.
    pub triangles: &'a [[u32; 3]],
}

/// Fraction of the colour lit by the ambient term.
const AMBIENT: f64 = 0.3;

/// A colour and depth buffer being drawn into through one camera.
#[derive(Clone, Debug)]
pub struct Canvas {
    camera: Camera,
    image: Image,
    depth: Vec<f64>,
}

impl Canvas {
    /// A canvas of the camera's size, cleared to `background`.
    pub fn new(camera: Camera, background: [u8; 3]) -> Canvas {
        let (w, h) = (camera.width, camera.height);
        Canvas {
            image: Image::new(w, h, [background[0], background[1], background[2], 255]),
            depth: vec![f64::INFINITY; w as usize * h as usize],
            camera,
        }
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The image drawn so far.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// The image, consuming the canvas.
    pub fn into_image(self) -> Image {
        self.image
    }

    /// The depth at a pixel (`INFINITY` where nothing opaque was drawn).
    pub fn depth(&self, x: u32, y: u32) -> Option<f64> {
        (x < self.image.width && y < self.image.height)
            .then(|| self.depth[y as usize * self.image.width as usize + x as usize])
    }

    /// Draws a mesh; returns the number of pixels written.
    pub fn draw(&mut self, mesh: Mesh<'_>, material: &Material) -> Result<usize, RenderError> {
        let n = mesh.positions.len();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v as usize >= n) {
                return Err(RenderError::Index {
                    triangle: t,
                    vertex: v,
                    vertices: n,
                });
            }
        }
        // Area-weighted vertex normals.
        let mut normals = vec![[0.0f64; 3]; n];
        for tri in mesh.triangles {
            let [a, b, c] = tri.map(|v| mesh.positions[v as usize]);
            let f = cross(sub(b, a), sub(c, a));
            for &v in tri {
                let m = &mut normals[v as usize];
                for k in 0..3 {
                    m[k] += f[k];
                }
            }
        }
        let fwd = self.camera.forward;
        let shade: Vec<f64> = normals
            .iter()
            .map(|m| {
                let lambert = unit(*m).map_or(1.0, |u| dot(u, fwd).abs());
                AMBIENT + (1.0 - AMBIENT) * lambert
            })
            .collect();
        let projected: Vec<Option<[f64; 3]>> = mesh
            .positions
            .iter()
            .map(|&p| self.camera.project(p))
            .collect();
        let mut written = 0;
        for tri in mesh.triangles {
            let [i, j, k] = tri.map(|v| v as usize);
            let (Some(a), Some(b), Some(c)) = (projected[i], projected[j], projected[k]) else {
                continue;
            };
            let world = [mesh.positions[i], mesh.positions[j], mesh.positions[k]];
            written += self.raster([a, b, c], [shade[i], shade[j], shade[k]], world, material);
        }
        Ok(written)
    }

    fn raster(&mut self, p: [[f64; 3]; 3], shade: [f64; 3], world: [V3; 3], m: &Material) -> usize {
        let area = edge(p[0], p[1], p[2]);
        if area == 0.0 || !area.is_finite() {
            return 0;
        }
        let (w, h) = (self.image.width as f64, self.image.height as f64);
        // The triangle's bounding box along axis `a`, clipped to [0, limit].
        let span = |a: usize, limit: f64| {
            let (lo, hi) = p
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                    (lo.min(q[a]), hi.max(q[a]))
                });
            (lo.max(0.0), hi.min(limit))
        };
        let ((x0, x1), (y0, y1)) = (span(0, w), span(1, h));
        if x0 >= x1 || y0 >= y1 {
            return 0;
        }
        // Orient clockwise on the screen so that the edge tests share one sign.
        let (p, shade, world, area) = if area < 0.0 {
            (
                [p[0], p[2], p[1]],
                [shade[0], shade[2], shade[1]],
                [world[0], world[2], world[1]],
                -area,
            )
        } else {
            (p, shade, world, area)
        };
        let opacity = f64::from(m.opacity.clamp(0.0, 1.0));
        let opaque = opacity >= 1.0;
        let width = self.image.width as usize;
        let mut written = 0;
        for y in (y0.floor() as usize)..(y1.ceil() as usize) {
            let py = y as f64 + 0.5;
            for x in (x0.floor() as usize)..(x1.ceil() as usize) {
                let q = [x as f64 + 0.5, py, 0.0];
                let w0 = edge(p[1], p[2], q);
                let w1 = edge(p[2], p[0], q);
                let w2 = edge(p[0], p[1], q);
                if !(covers(w0, p[1], p[2]) && covers(w1, p[2], p[0]) && covers(w2, p[0], p[1])) {
                    continue;
                }
                let (b0, b1, b2) = (w0 / area, w1 / area, w2 / area);
                let z = b0 * p[0][2] + b1 * p[1][2] + b2 * p[2][2];
                let at = y * width + x;
                if z >= self.depth[at] {
                    continue;
                }
                if let Some(plane) = &m.clip {
                    let wp: V3 = std::array::from_fn(|k| {
                        b0 * world[0][k] + b1 * world[1][k] + b2 * world[2][k]
                    });
                    if dot(plane.normal, wp) > plane.offset {
                        continue;
                    }
                }
                let s = (b0 * shade[0] + b1 * shade[1] + b2 * shade[2]).clamp(0.0, 1.0);
                let px = &mut self.image.rgba[at * 4..at * 4 + 4];
                for (c, &base) in px.iter_mut().zip(&m.colour) {
                    let lit = f64::from(base) * s;
                    let old = f64::from(*c);
                    *c = (opacity * lit + (1.0 - opacity) * old)
                        .round()
                        .clamp(0.0, 255.0) as u8;
                }
                px[3] = 255;
                if opaque {
                    self.depth[at] = z;
                }
                written += 1;
            }
        }
        written
    }
}

/// Twice the signed area of (a, b, c) in pixel space (positive when the triangle runs
/// clockwise on the screen, y pointing down).
fn edge(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// The top-left fill rule: a point on an edge belongs to the triangle when the edge is a
/// top or a left one, so that triangles sharing an edge cover each pixel once. With the
/// clockwise winding `raster` sets up, a left edge runs up the screen and a top edge runs
/// to the right.
fn covers(w: f64, a: [f64; 3], b: [f64; 3]) -> bool {
    if w != 0.0 {
        return w > 0.0;
    }
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    dy < 0.0 || (dy == 0.0 && dx > 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10x10 orthographic view of the square [0, 10]² in the z = 0 plane, looking down −z
    /// (x right, y up in the world; pixel (0, 0) is the world's top-left corner).
    fn camera() -> Camera {
        Camera::look_at(
            [5.0, 5.0, 10.0],
            [5.0, 5.0, 0.0],
            [0.0, 1.0, 0.0],
            Projection::Orthographic { height: 10.0 },
            10,
            10,
        )
        .expect("camera")
    }

    const RED: [u8; 3] = [255, 0, 0];
    const BLUE: [u8; 3] = [0, 0, 255];

    fn lit(canvas: &Canvas, x: u32, y: u32) -> [u8; 4] {
        canvas.image().pixel(x, y).expect("inside")
    }

    #[test]
    fn a_triangle_covers_exactly_the_pixels_whose_centres_it_contains() {
        let mut c = Canvas::new(camera(), [0, 0, 0]);
        // Lower-left half of the square: x + y <= 10 in world units (y up).
        let pos = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]];
        let n = c
            .draw(
                Mesh {
                    positions: &pos,
                    triangles: &[[0, 1, 2]],
                },
                &Material::opaque(RED),
            )
            .expect("draw");
        let mut expected = 0;
        for py in 0..10u32 {
            for px in 0..10u32 {
                let (wx, wy) = (f64::from(px) + 0.5, 10.0 - (f64::from(py) + 0.5));
                let inside = wx + wy < 10.0;
                let p = lit(&c, px, py);
                // Facing the headlight: full intensity.
                assert_eq!(p[..3] == [255, 0, 0], inside, "pixel ({px}, {py}): {p:?}");
                expected += usize::from(inside);
            }
        }
        assert_eq!(n, expected);
        assert_eq!(expected, 45);
    }

    #[test]
    fn two_triangles_sharing_an_edge_cover_each_pixel_once() {
        let mut c = Canvas::new(camera(), [0, 0, 0]);
        let pos = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 10.0, 0.0],
            [0.0, 10.0, 0.0],
        ];
        let half = Material {
            opacity: 0.5,
            ..Material::opaque([200, 200, 200])
        };
        let n = c
            .draw(
                Mesh {
                    positions: &pos,
                    triangles: &[[0, 1, 2], [0, 2, 3]],
                },
                &half,
            )
            .expect("draw");
        assert_eq!(
            n, 100,
            "the diagonal's pixels are drawn by one triangle only"
        );
        assert_eq!(lit(&c, 3, 3)[0], 100);
    }

    #[test]
    fn the_nearer_triangle_wins_whatever_the_drawing_order() {
        for order in [[0usize, 1], [1, 0]] {
            let mut c = Canvas::new(camera(), [0, 0, 0]);
            // Near (z = 1, closer to the eye at z = 10) is red, far (z = -1) blue.
            let near = [[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [0.0, 10.0, 1.0]];
            let far = [[0.0, 0.0, -1.0], [10.0, 0.0, -1.0], [10.0, 10.0, -1.0]];
            for &i in &order {
                let (pos, col) = if i == 0 { (&near, RED) } else { (&far, BLUE) };
                c.draw(
                    Mesh {
                        positions: pos,
                        triangles: &[[0, 1, 2]],
                    },
                    &Material::opaque(col),
                )
                .expect("draw");
            }
            // Pixel (6, 8): world (6.5, 1.5), inside both: the near one.
            assert_eq!(lit(&c, 6, 8)[..3], [255, 0, 0], "order {order:?}");
            // Pixel (8, 1): world (8.5, 8.5), only in the far one.
            assert_eq!(lit(&c, 8, 1)[..3], [0, 0, 255], "order {order:?}");
            assert_eq!(c.depth(6, 8), Some(9.0));
        }
    }

    #[test]
    fn transparency_blends_and_does_not_hide_what_is_behind() {
        let mut c = Canvas::new(camera(), [0, 0, 0]);
        let far = [[0.0, 0.0, -1.0], [10.0, 0.0, -1.0], [0.0, 10.0, -1.0]];
        let near = [[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [0.0, 10.0, 1.0]];
        let tri = [[0u32, 1, 2]];
        c.draw(
            Mesh {
                positions: &far,
                triangles: &tri,
            },
            &Material::opaque(BLUE),
        )
        .expect("draw");
        c.draw(
            Mesh {
                positions: &near,
                triangles: &tri,
            },
            &Material {
                opacity: 0.25,
                ..Material::opaque(RED)
            },
        )
        .expect("draw");
        let p = lit(&c, 1, 8);
        assert_eq!(p[..3], [64, 0, 191], "a quarter red over blue");
        assert_eq!(
            c.depth(1, 8),
            Some(11.0),
            "depth stays the opaque surface's"
        );
    }

    #[test]
    fn a_cut_away_plane_removes_one_side() {
        let mut c = Canvas::new(camera(), [0, 0, 0]);
        let pos = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 10.0, 0.0],
            [0.0, 10.0, 0.0],
        ];
        let m = Material {
            clip: Some(Plane {
                normal: [1.0, 0.0, 0.0],
                offset: 5.0,
            }),
            ..Material::opaque(RED)
        };
        let n = c
            .draw(
                Mesh {
                    positions: &pos,
                    triangles: &[[0, 1, 2], [0, 2, 3]],
                },
                &m,
            )
            .expect("draw");
        assert_eq!(n, 50);
        assert_eq!(lit(&c, 4, 5)[..3], [255, 0, 0]);
        assert_eq!(lit(&c, 5, 5)[..3], [0, 0, 0]);
    }

    #[test]
    fn shading_darkens_surfaces_seen_edge_on() {
        let mut c = Canvas::new(camera(), [0, 0, 0]);
        // A plane tilted 60 degrees away from the view: lambert 0.5.
        let t = 60f64.to_radians();
        let pos = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [0.0, 10.0 * t.cos(), -10.0 * t.sin()],
        ];
        c.draw(
            Mesh {
                positions: &pos,
                triangles: &[[0, 1, 2]],
            },
            &Material::opaque([200, 200, 200]),
        )
        .expect("draw");
        let expected = (200.0 * (AMBIENT + (1.0 - AMBIENT) * 0.5)).round() as u8;
        assert_eq!(lit(&c, 1, 9)[0], expected);
    }

    #[test]
    fn perspective_makes_far_things_smaller() {
        let cam = Camera::look_at(
            [0.0, 0.0, 10.0],
            [0.0; 3],
            [0.0, 1.0, 0.0],
            Projection::Perspective {
                fov_y: 90f64.to_radians(),
            },
            100,
            100,
        )
        .expect("camera");
        let near = cam.project([1.0, 0.0, 5.0]).expect("in front");
        let far = cam.project([1.0, 0.0, -10.0]).expect("in front");
        assert!((near[0] - 60.0).abs() < 1e-9, "{near:?}");
        assert!((far[0] - 52.5).abs() < 1e-9, "{far:?}");
        assert!(cam.project([0.0, 0.0, 11.0]).is_none(), "behind the eye");
    }

    #[test]
    fn framing_a_box_keeps_it_inside_the_image() {
        let cam = Camera::frame_box(
            [-1.0, -2.0, 0.0],
            [1.0, 2.0, 3.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            0.05,
            64,
            48,
        )
        .expect("camera");
        for c in [[-1.0, -2.0, 0.0], [1.0, 2.0, 3.0], [1.0, -2.0, 3.0]] {
            let p = cam.project(c).expect("projects");
            assert!(
                (0.0..=64.0).contains(&p[0]) && (0.0..=48.0).contains(&p[1]),
                "{p:?}"
            );
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut c = Canvas::new(camera(), [0, 0, 0]);
        let e = c.draw(
            Mesh {
                positions: &[[0.0; 3]],
                triangles: &[[0, 1, 2]],
            },
            &Material::opaque(RED),
        );
        assert!(matches!(e, Err(RenderError::Index { vertex: 1, .. })));
        assert!(
            Camera::look_at(
                [0.0; 3],
                [0.0; 3],
                [0.0, 0.0, 1.0],
                Projection::Orthographic { height: 1.0 },
                1,
                1
            )
            .is_err()
        );
        assert!(
            Image::new(2, 2, [0; 4])
                .blit(&Image::new(3, 1, [0; 4]), 0, 0)
                .is_err()
        );
    }

    #[test]
    fn png_round_trips_the_pixels() {
        let mut img = Image::new(3, 2, [10, 20, 30, 255]);
        img.blit(&Image::new(1, 1, [200, 0, 0, 255]), 2, 1)
            .expect("blit");
        let bytes = img.encode_png().expect("png");
        let mut dec = png::Decoder::new(Cursor::new(bytes))
            .read_info()
            .expect("header");
        let mut buf = vec![0; dec.output_buffer_size().expect("size")];
        let info = dec.next_frame(&mut buf).expect("frame");
        assert_eq!((info.width, info.height), (3, 2));
        assert_eq!(&buf[..4], &[10, 20, 30, 255]);
        assert_eq!(&buf[20..24], &[200, 0, 0, 255]);
    }
}
