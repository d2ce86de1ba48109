//! The report's pictures: renders of recorded frames (physics skin, skeleton and muscles,
//! LBS skin) with `nape-render`, and energy and error-against-run-time plots with
//! `plotters`, text in DejaVu Sans.

use std::sync::OnceLock;

use nape_render::{Camera, Canvas, Image, Material, Mesh};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ReportError;
use crate::frames::{Frame, Part};

/// Bone colour.
const BONE: [u8; 3] = [226, 214, 180];
/// FE muscle colour.
const MUSCLE: [u8; 3] = [190, 62, 52];
/// Physics skin colour.
const SKIN: [u8; 3] = [240, 150, 70];
/// LBS skin colour (blue, so the two skins are not confused).
const LBS_SKIN: [u8; 3] = [80, 125, 220];
/// Opacity of the skins over the muscles.
const SKIN_OPACITY: f32 = 0.5;
/// Background.
const BACKGROUND: [u8; 3] = [250, 250, 250];

/// Which way the camera looks at the neck.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// From the subject's right, the face to the left of the picture.
    Side,
    /// From in front, facing the subject.
    Front,
}

impl View {
    /// Name for captions.
    pub fn name(self) -> &'static str {
        match self {
            View::Side => "side view from the right, face to the left",
            View::Front => "front view",
        }
    }

    /// The viewing direction given the subject's anterior direction (horizontal, unit) and
    /// the vertical `z`.
    fn direction(self, anterior: [f64; 3]) -> [f64; 3] {
        match self {
            // anterior × z: looking along it puts anterior on the picture's left.
            View::Side => [anterior[1], -anterior[0], 0.0],
            View::Front => [-anterior[0], -anterior[1], -anterior[2]],
        }
    }
}

/// The rows of a movement figure.
const ROWS: [(&str, Option<Part>); 3] = [
    ("physics skin", Some(Part::Skin)),
    ("skeleton + muscles", None),
    ("linear blend skinning", Some(Part::LbsSkin)),
];

/// Labels above the columns of a movement figure.
pub struct Column {
    /// The frame.
    pub frame: Frame,
    /// Its label (`rest, t = 0.00 s`).
    pub label: String,
}

/// A movement figure: one column per frame, rows physics skin over the skeleton and
/// muscles, the skeleton and muscles alone, the LBS skin over them; every panel `panel`
/// pixels square, one camera for all, framing the skins of every column.
pub fn movement_figure(
    columns: &[Column],
    anterior: [f64; 3],
    view: View,
    panel: u32,
) -> Result<Image, ReportError> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in columns {
        for part in [Part::Skin, Part::LbsSkin] {
            if let Some((l, h)) = c
                .frame
                .bounds(part)
                .or_else(|| c.frame.bounds(Part::Muscle))
            {
                for k in 0..3 {
                    lo[k] = lo[k].min(l[k]);
                    hi[k] = hi[k].max(h[k]);
                }
            }
        }
    }
    if !lo[0].is_finite() {
        return Err(ReportError::Render(
            "the frames have no skin and no muscle to frame".into(),
        ));
    }
    let camera = Camera::frame_box(
        lo,
        hi,
        view.direction(anterior),
        [0.0, 0.0, 1.0],
        0.04,
        panel,
        panel,
    )
    .map_err(|e| ReportError::Render(e.to_string()))?;
    let title_h = 26;
    let mut out = Image::new(
        panel * columns.len() as u32,
        title_h + panel * ROWS.len() as u32,
        [255, 255, 255, 255],
    );
    for (ci, c) in columns.iter().enumerate() {
        for (ri, (_, skin)) in ROWS.iter().enumerate() {
            let img = render_panel(&c.frame, &camera, *skin)?;
            out.blit(&img, ci as u32 * panel, title_h + ri as u32 * panel)
                .map_err(|e| ReportError::Render(e.to_string()))?;
        }
    }
    let mut labels: Vec<(i32, i32, String, u32)> = Vec::new();
    for (ci, c) in columns.iter().enumerate() {
        labels.push((ci as i32 * panel as i32 + 6, 5, c.label.clone(), 16));
        for (ri, (name, _)) in ROWS.iter().enumerate() {
            labels.push((
                ci as i32 * panel as i32 + 6,
                (title_h + ri as u32 * panel) as i32 + 4,
                name.to_string(),
                13,
            ));
        }
    }
    draw_labels(&mut out, &labels)?;
    Ok(out)
}

/// One panel: bones and muscles opaque, then the chosen skin half transparent.
fn render_panel(frame: &Frame, camera: &Camera, skin: Option<Part>) -> Result<Image, ReportError> {
    let mut canvas = Canvas::new(camera.clone(), BACKGROUND);
    let mut layers = vec![
        (Part::Bone, Material::opaque(BONE)),
        (Part::Muscle, Material::opaque(MUSCLE)),
    ];
    if let Some(s) = skin {
        let colour = if s == Part::LbsSkin { LBS_SKIN } else { SKIN };
        layers.push((
            s,
            Material {
                opacity: SKIN_OPACITY,
                ..Material::opaque(colour)
            },
        ));
    }
    for (part, material) in layers {
        canvas
            .draw(
                Mesh {
                    positions: &frame.points,
                    triangles: frame.triangles(part),
                },
                &material,
            )
            .map_err(|e| ReportError::Render(e.to_string()))?;
    }
    Ok(canvas.into_image())
}

/// Registers DejaVu Sans with plotters once.
fn font() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "the embedded DejaVu Sans font does not load".to_string())
        })
        .clone()
        .map_err(ReportError::Plot)
}

/// Draws text labels (x, y, text, size in pixels) onto an image.
fn draw_labels(img: &mut Image, labels: &[(i32, i32, String, u32)]) -> Result<(), ReportError> {
    font()?;
    let (w, h) = (img.width(), img.height());
    let mut rgb = to_rgb(img);
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        for (x, y, text, size) in labels {
            root.draw_text(
                text,
                &("sans-serif", *size as f64).into_font().color(&BLACK),
                (*x, *y),
            )
            .map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    *img = Image::from_rgb(w, h, &rgb)
        .ok_or_else(|| ReportError::Render("label buffer size".into()))?;
    Ok(())
}

fn to_rgb(img: &Image) -> Vec<u8> {
    let mut rgb = Vec::with_capacity(img.width() as usize * img.height() as usize * 3);
    for y in 0..img.height() {
        for x in 0..img.width() {
            let p = img.pixel(x, y).unwrap_or([0; 4]);
            rgb.extend_from_slice(&p[..3]);
        }
    }
    rgb
}

fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> ReportError {
    ReportError::Plot(e.to_string())
}

/// A `width` × `height` plot on a white bitmap: `draw` draws it on the root area.
fn plot_image(
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), ReportError>,
) -> Result<Image, ReportError> {
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root)?;
        root.present().map_err(plot_error)?;
    }
    Image::from_rgb(width, height, &rgb).ok_or_else(|| ReportError::Plot("plot buffer size".into()))
}

/// The plots' legend: the labelled series in a pale box at the upper right.
fn draw_legend<'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
) -> Result<(), ReportError> {
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(plot_error)
}

/// One energy sample: time, kinetic, potential, total (J).
pub type EnergySample = [f64; 4];

/// Energy over time: kinetic, potential and total, a vertical line at a failure.
pub fn energy_plot(
    title: &str,
    samples: &[EnergySample],
    failure_time: Option<f64>,
    width: u32,
    height: u32,
) -> Result<Image, ReportError> {
    font()?;
    if samples.is_empty() {
        return Err(ReportError::Plot(format!("{title}: no energy samples")));
    }
    let t_max = samples
        .iter()
        .map(|s| s[0])
        .chain(failure_time)
        .fold(0.0f64, f64::max)
        .max(1e-3)
        // Room for the failure line right of the last sample.
        * if failure_time.is_some() { 1.04 } else { 1.0 };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in samples {
        for &v in &s[1..] {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return Err(ReportError::Plot(format!("{title}: no finite energy")));
    }
    let pad = ((hi - lo) * 0.08).max(1e-6);
    let (lo, hi) = (lo - pad, hi + pad);
    plot_image(width, height, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_max, lo..hi)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("simulated time (s)")
            .y_desc("energy (J)")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_error)?;
        // The total first, wide and grey, so that a component equal to it stays visible.
        let series: [(&str, usize, RGBColor, u32); 3] = [
            ("total", 3, RGBColor(150, 150, 150), 5),
            ("potential", 2, RGBColor(40, 110, 190), 2),
            ("kinetic", 1, RGBColor(214, 96, 40), 2),
        ];
        for (name, k, colour, width) in series {
            chart
                .draw_series(LineSeries::new(
                    samples
                        .iter()
                        .filter(|s| s[k].is_finite())
                        .map(|s| (s[0], s[k])),
                    colour.stroke_width(width),
                ))
                .map_err(plot_error)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(width))
                });
        }
        if let Some(t) = failure_time {
            chart
                .draw_series(LineSeries::new(vec![(t, lo), (t, hi)], RED.stroke_width(2)))
                .map_err(plot_error)?
                .label("simulation failed")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(2)));
        }
        draw_legend(&mut chart)?;
        Ok(())
    })
}

/// One setting of an error-against-run-time study, as the plot draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorPoint {
    /// Wall time of stepping per simulated second, ms.
    pub wall_ms_per_sim_s: f64,
    /// RMS skin error against the reference, mm.
    pub rms_skin_mm: f64,
    /// `backward-euler` (blue), `newmark` (green), `bdf2` (orange), anything else grey.
    pub integrator: String,
    /// On the Pareto front (joined in red).
    pub on_front: bool,
    /// The runtime's default setting (ringed in black).
    pub default: bool,
}

/// RMS skin error against run time, both axes logarithmic: a dot per setting coloured by
/// integrator, the Pareto front joined and ringed in red, the default setting ringed in black.
pub fn error_plot(
    title: &str,
    points: &[ErrorPoint],
    width: u32,
    height: u32,
) -> Result<Image, ReportError> {
    font()?;
    let points: Vec<&ErrorPoint> = points
        .iter()
        .filter(|p| p.wall_ms_per_sim_s > 0.0 && p.rms_skin_mm.is_finite())
        .collect();
    if points.is_empty() {
        return Err(ReportError::Plot(format!("{title}: no completed setting")));
    }
    // An exact match with the reference would sit at minus infinity.
    let y = |p: &ErrorPoint| p.rms_skin_mm.max(1e-6);
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        (lo / 1.5, hi * 1.5)
    };
    let (x0, x1) = range(&mut points.iter().map(|p| p.wall_ms_per_sim_s));
    let (y0, y1) = range(&mut points.iter().map(|p| y(p)));
    plot_image(width, height, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(64)
            // Ticks at powers of two: a sweep often spans less than a decade.
            .build_cartesian_2d(
                (x0..x1).log_scale().base(2.0),
                (y0..y1).log_scale().base(2.0),
            )
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("wall ms per simulated second")
            .y_desc("RMS skin error (mm)")
            .label_style(("sans-serif", 12))
            .x_label_formatter(&|v| significant(*v))
            .y_label_formatter(&|v| significant(*v))
            .draw()
            .map_err(plot_error)?;
        let grey = RGBColor(120, 120, 120);
        let known = ["backward-euler", "newmark", "bdf2"];
        for (name, colour) in [
            ("backward-euler", RGBColor(40, 90, 210)),
            ("newmark", RGBColor(30, 150, 60)),
            ("bdf2", RGBColor(230, 130, 20)),
            ("other", grey),
        ] {
            let mine: Vec<&&ErrorPoint> = points
                .iter()
                .filter(|p| {
                    p.integrator == name
                        || (name == "other" && !known.contains(&p.integrator.as_str()))
                })
                .collect();
            if mine.is_empty() {
                continue;
            }
            chart
                .draw_series(
                    mine.iter()
                        .map(|p| Circle::new((p.wall_ms_per_sim_s, y(p)), 4, colour.filled())),
                )
                .map_err(plot_error)?
                .label(name)
                .legend(move |(x, y)| Circle::new((x, y), 4, colour.filled()));
        }
        let mut front: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.on_front)
            .map(|p| (p.wall_ms_per_sim_s, y(p)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(front.clone(), RED.stroke_width(2)))
            .map_err(plot_error)?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(2)));
        chart
            .draw_series(
                front
                    .iter()
                    .map(|&p| Circle::new(p, 7, RED.stroke_width(2))),
            )
            .map_err(plot_error)?;
        chart
            .draw_series(
                points
                    .iter()
                    .filter(|p| p.default)
                    .map(|p| Circle::new((p.wall_ms_per_sim_s, y(p)), 11, BLACK.stroke_width(3))),
            )
            .map_err(plot_error)?
            .label("default setting")
            .legend(|(x, y)| Circle::new((x, y), 6, BLACK.stroke_width(2)));
        draw_legend(&mut chart)?;
        Ok(())
    })
}

/// A positive number with three significant digits (`0.0313`, `512`).
fn significant(v: f64) -> String {
    let digits = (2.0 - v.abs().log10().floor()).clamp(0.0, 12.0) as usize;
    format!("{v:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_plot_marks_the_front_and_rings_the_default() {
        let point =
            |ms: f64, mm: f64, integrator: &str, on_front: bool, default: bool| ErrorPoint {
                wall_ms_per_sim_s: ms,
                rms_skin_mm: mm,
                integrator: integrator.into(),
                on_front,
                default,
            };
        let count = |img: &Image, hit: &dyn Fn([u8; 4]) -> bool| {
            (0..img.height())
                .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
                .filter(|&(x, y)| img.pixel(x, y).is_some_and(hit))
                .count()
        };
        let red = |p: [u8; 4]| p[0] > 200 && p[1] < 40 && p[2] < 40;
        let green = |p: [u8; 4]| p[1] > 120 && p[0] < 60 && p[2] < 90;
        let points = [
            point(100.0, 1.0, "backward-euler", true, false),
            point(200.0, 0.5, "backward-euler", true, true),
            point(400.0, 0.2, "backward-euler", true, false),
            point(300.0, 2.0, "newmark", false, false),
        ];
        let img = error_plot("test", &points, 500, 320).expect("plot");
        assert_eq!((img.width(), img.height()), (500, 320));
        let with_front = count(&img, &red);
        assert!(
            with_front > 150,
            "the front is drawn: {with_front} red pixels"
        );
        assert!(count(&img, &green) > 20, "the Newmark setting is drawn");
        // Without a front (and without a default) the red is the legend's line alone.
        let off: Vec<ErrorPoint> = points
            .iter()
            .map(|p| ErrorPoint {
                on_front: false,
                default: false,
                ..p.clone()
            })
            .collect();
        let plain = error_plot("test", &off, 500, 320).expect("plot");
        assert!(count(&plain, &red) * 3 < with_front, "the front adds red");
        let dark = |p: [u8; 4]| p[0] < 40 && p[1] < 40 && p[2] < 40;
        assert!(
            count(&img, &dark) > count(&plain, &dark) + 60,
            "the default ring"
        );
        assert!(error_plot("none", &[], 100, 100).is_err());
    }

    #[test]
    fn the_energy_plot_draws_its_lines_and_the_failure() {
        let samples: Vec<EnergySample> = (0..50)
            .map(|i| {
                let t = f64::from(i) * 0.02;
                [t, t, 1.0 - t, 1.0]
            })
            .collect();
        let img = energy_plot("test", &samples, Some(0.5), 400, 240).expect("plot");
        let mut red = 0;
        let mut dark = 0;
        for y in 0..240 {
            for x in 0..400 {
                let p = img.pixel(x, y).expect("inside");
                red += usize::from(p[0] > 200 && p[1] < 40 && p[2] < 40);
                dark += usize::from(p[0] < 60 && p[1] < 60 && p[2] < 60);
            }
        }
        assert!(red > 100, "the failure line is drawn: {red} red pixels");
        assert!(dark > 300, "axes and text are drawn: {dark}");
        let blue = (0..240)
            .flat_map(|y| (0..400).map(move |x| (x, y)))
            .filter(|&(x, y)| img.pixel(x, y).is_some_and(|p| p[2] > 150 && p[0] < 80))
            .count();
        assert!(blue > 100, "the potential line is drawn: {blue}");
        assert!(energy_plot("empty", &[], None, 100, 100).is_err());
    }

    #[test]
    fn a_movement_figure_shows_muscle_through_the_skin() {
        // A muscle box inside a larger skin box, seen from the side.
        let cube = |s: f64, base: u32| -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
            let p: Vec<[f64; 3]> = (0..8)
                .map(|i| {
                    [
                        if i & 1 == 0 { -s } else { s },
                        if i & 2 == 0 { -s } else { s },
                        if i & 4 == 0 { -s } else { s },
                    ]
                })
                .collect();
            let faces = [
                [0, 1, 3, 2],
                [4, 6, 7, 5],
                [0, 4, 5, 1],
                [2, 3, 7, 6],
                [0, 2, 6, 4],
                [1, 5, 7, 3],
            ];
            let t = faces
                .iter()
                .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
                .map(|t: [u32; 3]| t.map(|v| v + base))
                .collect();
            (p, t)
        };
        let (mut points, skin) = cube(1.0, 0);
        let (mp, muscle) = cube(0.5, 8);
        points.extend(mp);
        let mut frame = Frame {
            points,
            ..Frame::default()
        };
        frame.layers.insert(Part::Skin, skin.clone());
        frame.layers.insert(Part::LbsSkin, skin);
        frame.layers.insert(Part::Muscle, muscle);
        let columns = [Column {
            frame,
            label: "rest".into(),
        }];
        let img = movement_figure(&columns, [0.0, -1.0, 0.0], View::Side, 100).expect("figure");
        assert_eq!((img.width(), img.height()), (100, 26 + 300));
        // Centre of the first row: muscle red under the semi-transparent skin.
        let p = img.pixel(50, 26 + 50).expect("inside");
        assert!(p[0] > p[1] + 40 && p[0] > p[2] + 40, "reddish: {p:?}");
        // Centre of the second row: the muscle alone, red, and unlike the first row.
        let m = img.pixel(50, 26 + 150).expect("inside");
        assert!(m[0] > m[1] + 60 && m[0] > m[2] + 60, "red: {m:?}");
        assert_ne!(m, p, "the skin tints the first row");
        // Third row: blue LBS skin over red muscle: more blue than in the first row.
        let q = img.pixel(50, 26 + 250).expect("inside");
        assert!(q[2] > p[2] + 20, "{q:?} against {p:?}");
    }
}
