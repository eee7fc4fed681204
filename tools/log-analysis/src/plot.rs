//! PNG plots of a [`Report`] (Figures 4.13, 4.14, 4.17, 4.18, 4.19 and velocity tracking).
//!
//! Text needs a TrueType font: `$ARTEMIS_PLOT_FONT`, else DejaVu Sans / Liberation Sans from
//! the usual Debian paths. Without one the plots are drawn without titles, labels or legends
//! (the CSV and the summary table carry the numbers), rather than failing.

use crate::Report;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const W: u32 = 1200;
const H: u32 = 700;

/// Whether a font was found and registered.
pub fn text_available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let mut candidates: Vec<PathBuf> = Vec::new();
        if let Some(p) = std::env::var_os("ARTEMIS_PLOT_FONT") {
            candidates.push(p.into());
        }
        for p in [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ] {
            candidates.push(p.into());
        }
        for p in candidates {
            if let Ok(bytes) = std::fs::read(&p) {
                // Registered once for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// One line: label, y values (x is the report's time), colour.
struct Line<'a>(&'a str, &'a [f64], RGBColor);

fn range(ys: &[&[f64]]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for y in ys.iter().flat_map(|s| s.iter()).filter(|v| v.is_finite()) {
        lo = lo.min(*y);
        hi = hi.max(*y);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05)
        .max(0.05 * hi.abs().max(lo.abs()))
        .max(1e-3);
    (lo - pad, hi + pad)
}

/// Splits a series at NaN so undefined stretches are gaps, not lines to zero.
fn segments<'a>(t: &'a [f64], y: &'a [f64]) -> impl Iterator<Item = Vec<(f64, f64)>> + 'a {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < y.len() && !y[i].is_finite() {
            i += 1;
        }
        if i >= y.len() {
            return None;
        }
        let mut seg = Vec::new();
        while i < y.len() && y[i].is_finite() {
            seg.push((t[i], y[i]));
            i += 1;
        }
        Some(seg)
    })
}

fn lines(area: &Area, t: &[f64], title: &str, ylabel: &str, ls: &[Line]) -> Result<(), String> {
    let text = text_available();
    let x0 = t.first().copied().unwrap_or(0.0);
    let x1 = t.last().copied().unwrap_or(1.0).max(x0 + 1e-3);
    let (y0, y1) = range(&ls.iter().map(|l| l.1).collect::<Vec<_>>());
    let mut b = ChartBuilder::on(area);
    b.margin(10);
    if text {
        b.caption(title, ("sans-serif", 22))
            .x_label_area_size(40)
            .y_label_area_size(70);
    } else {
        b.x_label_area_size(5).y_label_area_size(5);
    }
    let mut chart = b.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("robot time [s]").y_desc(ylabel);
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(err)?;
    for l in ls {
        let color = l.2;
        let mut first = true;
        for seg in segments(t, l.1) {
            let s = chart
                .draw_series(LineSeries::new(seg, color.stroke_width(2)))
                .map_err(err)?;
            if first && text {
                s.label(l.0).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
            first = false;
        }
    }
    if text && ls.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Writes every plot into `dir`; returns the files written.
pub fn write_all(r: &Report, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let t = &r.t[..];
    let mut out = Vec::new();
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let green = RGBColor(44, 160, 44);

    // Figure 4.13: PGM over time and its histogram.
    let p = dir.join("pgm.png");
    let a = BitMapBackend::new(&p, (W, H)).into_drawing_area();
    a.fill(&WHITE).map_err(err)?;
    let (top, bottom) = a.split_vertically(H / 2);
    lines(
        &top,
        t,
        "Passive gait measure, Eq. 4.1",
        "PGM",
        &[Line("PGM", &r.pgm, blue)],
    )?;
    {
        let text = text_available();
        let n = r.pgm_histogram.len().max(1);
        let ymax = r.pgm_histogram.iter().copied().max().unwrap_or(1).max(1);
        let mut b = ChartBuilder::on(&bottom);
        b.margin(10);
        if text {
            let cap = format!("PGM histogram (mean {:.3})", r.pgm_mean.unwrap_or(f64::NAN));
            b.caption(cap, ("sans-serif", 22))
                .x_label_area_size(40)
                .y_label_area_size(70);
        }
        let mut chart = b
            .build_cartesian_2d(0.0..1.0f64, 0..ymax + ymax / 20 + 1)
            .map_err(err)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("PGM").y_desc("ticks");
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(err)?;
        let w = 1.0 / n as f64;
        chart
            .draw_series(r.pgm_histogram.iter().enumerate().map(|(i, &c)| {
                Rectangle::new([(i as f64 * w, 0), ((i + 1) as f64 * w, c)], blue.filled())
            }))
            .map_err(err)?;
    }
    a.present().map_err(err)?;
    out.push(p.clone());

    // Figure 4.14: CoT raw and windowed.
    let p = dir.join("cot.png");
    let a = BitMapBackend::new(&p, (W, H)).into_drawing_area();
    a.fill(&WHITE).map_err(err)?;
    lines(
        &a,
        t,
        "Cost of transport, Eq. 4.2",
        "CoT",
        &[
            Line("raw", &r.cot, blue),
            Line("5 s window", &r.cot_window, orange),
        ],
    )?;
    a.present().map_err(err)?;
    out.push(p.clone());

    // Figure 4.17: Froude number.
    let p = dir.join("froude.png");
    let a = BitMapBackend::new(&p, (W, H)).into_drawing_area();
    a.fill(&WHITE).map_err(err)?;
    lines(
        &a,
        t,
        "Froude number, Eq. 4.3",
        "Fr",
        &[Line("Fr", &r.froude, blue)],
    )?;
    a.present().map_err(err)?;
    out.push(p.clone());

    // Figure 4.18: CoM z position and velocity.
    let p = dir.join("com_z.png");
    let a = BitMapBackend::new(&p, (W, H)).into_drawing_area();
    a.fill(&WHITE).map_err(err)?;
    let (top, bottom) = a.split_vertically(H / 2);
    // Figure 4.18: the achieved CoM height against the whole-body controller's target (the
    // planned ballistic flight and stance arc while stepping).
    let target: Vec<f64> = r
        .com_z
        .iter()
        .zip(&r.com_error_z)
        .map(|(z, e)| z - e)
        .collect();
    lines(
        &top,
        t,
        "CoM height",
        "z [m]",
        &[
            Line("achieved", &r.com_z, blue),
            Line("WBC target", &target, green),
        ],
    )?;
    lines(
        &bottom,
        t,
        "CoM vertical velocity",
        "dz/dt [m/s]",
        &[Line("vz", &r.com_vz, orange)],
    )?;
    a.present().map_err(err)?;
    out.push(p.clone());

    // Figure 4.19: contact timelines (left offset by 1.5 so both are visible).
    let p = dir.join("contact.png");
    let a = BitMapBackend::new(&p, (W, H)).into_drawing_area();
    a.fill(&WHITE).map_err(err)?;
    let to =
        |c: &[bool], off: f64| -> Vec<f64> { c.iter().map(|&b| b as u8 as f64 + off).collect() };
    let mut series = vec![
        (
            "left, force sensors (+1.5)",
            to(&r.contact_force[0], 1.5),
            green,
        ),
        ("right, force sensors", to(&r.contact_force[1], 0.0), green),
    ];
    if let Some(est) = &r.contact_est {
        // A gap (NaN) before the first estimate, not a false "flight" at 0.
        let from = |mut v: Vec<f64>| {
            let n = r.contact_est_from.min(v.len());
            v[..n].fill(f64::NAN);
            v
        };
        series.push(("left, estimated (+1.5)", from(to(&est[0], 1.5)), blue));
        series.push(("right, estimated", from(to(&est[1], 0.0)), orange));
    }
    let ls: Vec<Line> = series.iter().map(|(n, y, c)| Line(n, y, *c)).collect();
    lines(
        &a,
        t,
        "Contact (1 = in contact); left on top",
        "contact",
        &ls,
    )?;
    a.present().map_err(err)?;
    out.push(p.clone());

    // Commanded vs achieved base velocity.
    let p = dir.join("velocity.png");
    let a = BitMapBackend::new(&p, (W, H)).into_drawing_area();
    a.fill(&WHITE).map_err(err)?;
    let parts = a.split_evenly((3, 1));
    let names = [
        ("forward velocity", "vx [m/s]"),
        ("lateral velocity", "vy [m/s]"),
        ("yaw rate", "[rad/s]"),
    ];
    for (k, part) in parts.iter().enumerate() {
        lines(
            part,
            t,
            &format!("Commanded vs achieved {}", names[k].0),
            names[k].1,
            &[
                Line("commanded", &r.commanded[k], orange),
                Line("achieved", &r.achieved[k], blue),
            ],
        )?;
    }
    a.present().map_err(err)?;
    out.push(p.clone());
    Ok(out)
}
