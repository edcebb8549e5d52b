//! Layout and drawing of a learning-curve plot: axes, ticks, grid, lines, mean ± s.e.m. bands, legend, title.

use super::canvas::{Canvas, Rect, Rgb, mix};
use super::font::{self, text_height, text_width};
use super::stats::{Xy, mean_sem, sorted_xy};
use super::{Curve, PlotError, Result};
use std::path::Path;

/// Width of the image in pixels.
pub const WIDTH: usize = 960;
/// Height of the image in pixels.
pub const HEIGHT: usize = 600;

/// Series colours, in order (the "tab10" palette).
pub const PALETTE: [Rgb; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];
/// Opacity of the s.e.m. band.
pub const BAND_ALPHA: f64 = 0.25;

const WHITE: Rgb = [255, 255, 255];
const INK: Rgb = [40, 40, 40];
const GRID: Rgb = [228, 228, 228];
const FRAME: Rgb = [90, 90, 90];
const LEGEND_BORDER: Rgb = [200, 200, 200];
const LINE_WIDTH: f64 = 2.5;
const SEED_LINE_WIDTH: f64 = 1.2;
const SEED_TINT: f64 = 0.55;
const TEXT_SCALE: usize = 2;
const TITLE_SCALE: usize = 3;
const TICK_LEN: i64 = 5;
const LEGEND_CHARS: usize = 26;
const LEGEND_ROW: i64 = 24;
const SWATCH: i64 = 28;
/// The y axis spans [Y_LO, Y_HI] so that lines at 0 and 1 stay clear of the frame.
const Y_LO: f64 = -0.04;
const Y_HI: f64 = 1.04;

/// The band colour of palette colour `c` over the white background.
pub fn band_colour(c: Rgb) -> Rgb {
    mix(WHITE, c, BAND_ALPHA)
}

/// What is drawn in one colour: one run's line, or the mean and s.e.m. band of several seeds (with
/// each seed as a thin tinted line).
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text of the series (for a single run, its name).
    pub label: String,
    /// The runs, each with its legend name.
    pub runs: Vec<(String, Curve)>,
    /// Draw the runs' mean ± s.e.m. rather than the lines alone.
    pub mean: bool,
}

/// Renders `curves` (name, curve) to a PNG at `out`: one line per run, or with `mean` all runs as seeds
/// of one experiment (mean line and shaded standard error band, seeds as thin lines).
pub fn render_png(curves: &[(String, Curve)], mean: bool, out: &Path, title: &str) -> Result<()> {
    let series: Vec<Series> = if mean {
        vec![Series {
            label: "mean".into(),
            runs: curves.to_vec(),
            mean: true,
        }]
    } else {
        curves
            .iter()
            .map(|(name, curve)| Series {
                label: name.clone(),
                runs: vec![(name.clone(), curve.clone())],
                mean: false,
            })
            .collect()
    };
    render_series(&series, out, title)
}

/// Renders any mix of single runs and seed groups, one colour each, to a PNG at `out`.
pub fn render_series(series: &[Series], out: &Path, title: &str) -> Result<()> {
    if series.iter().all(|s| s.runs.is_empty()) {
        return Err(PlotError::Invalid("no runs to plot".into()));
    }
    draw(series, title).save_png(out)
}

struct LegendEntry {
    text: String,
    colour: Rgb,
    indent: i64,
    width: f64,
    band: bool,
}

fn legend_entries(series: &[Series]) -> Vec<LegendEntry> {
    let mut out = Vec::new();
    for (i, s) in series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        if s.mean {
            out.push(LegendEntry {
                text: format!("{} ± s.e.m. (n={})", s.label, s.runs.len()),
                colour,
                indent: 0,
                width: LINE_WIDTH,
                band: true,
            });
            for (name, _) in &s.runs {
                out.push(LegendEntry {
                    text: name.clone(),
                    colour: mix(colour, WHITE, SEED_TINT),
                    indent: 12,
                    width: SEED_LINE_WIDTH + 0.8,
                    band: false,
                });
            }
        } else {
            for (name, _) in &s.runs {
                out.push(LegendEntry {
                    text: name.clone(),
                    colour,
                    indent: 0,
                    width: LINE_WIDTH,
                    band: false,
                });
            }
        }
    }
    for e in &mut out {
        e.text = truncate(&e.text, LEGEND_CHARS - (e.indent as usize / 6));
    }
    out
}

fn truncate(s: &str, max_chars: usize) -> String {
    if s.chars().count() <= max_chars {
        s.to_owned()
    } else {
        let keep: String = s.chars().take(max_chars.saturating_sub(2)).collect();
        format!("{keep}..")
    }
}

/// Where things go.
pub(crate) struct Layout {
    /// The plot area (inside the frame).
    pub plot: Rect,
    legend_x: i64,
    legend_w: i64,
    x_hi: f64,
}

impl Layout {
    fn new(series: &[Series], entries: &[LegendEntry]) -> Self {
        let th = text_height(TEXT_SCALE) as i64;
        let top = 14 + text_height(TITLE_SCALE) as i64 + 14;
        let left = 14 + th + 10 + text_width("1.0", TEXT_SCALE) as i64 + 8 + TICK_LEN;
        let bottom = TICK_LEN + 6 + th + 10 + th + 12;
        let text_w = entries
            .iter()
            .map(|e| e.indent + text_width(&e.text, TEXT_SCALE) as i64)
            .max()
            .unwrap_or(0);
        let legend_w = 10 + SWATCH + 8 + text_w + 10;
        let legend_x = WIDTH as i64 - 12 - legend_w;
        let plot = Rect {
            x0: left,
            y0: top,
            x1: legend_x - 16,
            y1: HEIGHT as i64 - bottom,
        };
        let x_max = series
            .iter()
            .flat_map(|s| &s.runs)
            .flat_map(|(_, c)| &c.points)
            .map(|p| p.env_steps as f64)
            .fold(0.0, f64::max);
        let x_hi = if x_max > 0.0 { x_max * 1.03 } else { 1.0 };
        Self {
            plot,
            legend_x,
            legend_w,
            x_hi,
        }
    }

    fn px(&self, x: f64) -> f64 {
        self.plot.x0 as f64 + x / self.x_hi * (self.plot.x1 - self.plot.x0) as f64
    }

    /// Pixel row (continuous) of success rate `y`.
    pub fn py(&self, y: f64) -> f64 {
        self.plot.y0 as f64 + (Y_HI - y) / (Y_HI - Y_LO) * (self.plot.y1 - self.plot.y0) as f64
    }

    fn to_px(&self, xy: &[(f64, f64)]) -> Vec<(f64, f64)> {
        xy.iter().map(|&(x, y)| (self.px(x), self.py(y))).collect()
    }
}

/// Where the plot area of `series` lies, for tests.
#[cfg(test)]
pub(crate) fn layout(series: &[Series]) -> Layout {
    Layout::new(series, &legend_entries(series))
}

/// The smallest of 1, 2, 5 times a power of ten that is at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let m = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Labels of env-step ticks: `0`, then with a k/M/G suffix chosen by the largest tick.
fn step_labels(ticks: &[f64], step: f64) -> Vec<String> {
    let top = ticks.last().copied().unwrap_or(0.0);
    let (unit, suffix) = if top >= 1e9 {
        (1e9, "G")
    } else if top >= 1e6 {
        (1e6, "M")
    } else if top >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let decimals = (-(step / unit).log10().floor()).max(0.0) as usize;
    ticks
        .iter()
        .map(|&v| {
            if v == 0.0 {
                "0".to_owned()
            } else {
                format!("{:.*}{suffix}", decimals, v / unit)
            }
        })
        .collect()
}

/// Tick positions and labels on [0, x_hi] that fit `width_px` without overlapping.
fn x_ticks(x_hi: f64, width_px: f64) -> (Vec<f64>, Vec<String>) {
    let mut step = nice_step(x_hi / 8.0);
    loop {
        let n = (x_hi / step + 1e-9).floor() as usize;
        let ticks: Vec<f64> = (0..=n).map(|k| k as f64 * step).collect();
        let labels = step_labels(&ticks, step);
        let widest = labels
            .iter()
            .map(|l| text_width(l, TEXT_SCALE))
            .max()
            .unwrap_or(0) as f64;
        if widest + 14.0 <= step / x_hi * width_px || n <= 1 {
            return (ticks, labels);
        }
        step = nice_step(step * 1.01);
    }
}

fn draw(series: &[Series], title: &str) -> Canvas {
    let entries = legend_entries(series);
    let l = Layout::new(series, &entries);
    let p = l.plot;
    let mut c = Canvas::new(WIDTH, HEIGHT, WHITE);
    let (xt, xl) = x_ticks(l.x_hi, (p.x1 - p.x0) as f64);
    let yt: Vec<f64> = (0..=5).map(|k| f64::from(k) * 0.2).collect();

    // Grid.
    for &x in &xt {
        let px = l.px(x).round() as i64;
        c.fill(
            Rect {
                x0: px,
                y0: p.y0,
                x1: px + 1,
                y1: p.y1,
            },
            GRID,
        );
    }
    for &y in &yt {
        let py = l.py(y).round() as i64;
        c.fill(
            Rect {
                x0: p.x0,
                y0: py,
                x1: p.x1,
                y1: py + 1,
            },
            GRID,
        );
    }

    // Data: bands under everything, then seed lines, then the main lines.
    let xy: Vec<Vec<Xy>> = series
        .iter()
        .map(|s| s.runs.iter().map(|(_, curve)| sorted_xy(curve)).collect())
        .collect();
    let means: Vec<Option<Xy>> = series
        .iter()
        .zip(&xy)
        .enumerate()
        .map(|(i, (s, runs))| {
            if !s.mean {
                return None;
            }
            let m = mean_sem(runs);
            let columns: Vec<(f64, f64, f64)> = (0..m.x.len())
                .map(|k| {
                    let hi = (m.mean[k] + m.sem[k]).min(1.0);
                    let lo = (m.mean[k] - m.sem[k]).max(0.0);
                    (l.px(m.x[k]), l.py(hi), l.py(lo))
                })
                .collect();
            c.band(&columns, PALETTE[i % PALETTE.len()], BAND_ALPHA, p);
            Some(m.x.iter().copied().zip(m.mean.iter().copied()).collect())
        })
        .collect();
    for (i, (s, runs)) in series.iter().zip(&xy).enumerate() {
        if s.mean {
            let tint = mix(PALETTE[i % PALETTE.len()], WHITE, SEED_TINT);
            for run in runs {
                c.polyline(&l.to_px(run), SEED_LINE_WIDTH, tint, p);
            }
        }
    }
    for (i, (runs, mean)) in xy.iter().zip(&means).enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        match mean {
            Some(m) => c.polyline(&l.to_px(m), LINE_WIDTH, colour, p),
            None => {
                for run in runs {
                    c.polyline(&l.to_px(run), LINE_WIDTH, colour, p);
                }
            }
        }
    }

    // Frame, ticks and tick labels.
    c.fill(
        Rect {
            x0: p.x0 - 1,
            y0: p.y0 - 1,
            x1: p.x1 + 1,
            y1: p.y0,
        },
        FRAME,
    );
    c.fill(
        Rect {
            x0: p.x0 - 1,
            y0: p.y1,
            x1: p.x1 + 1,
            y1: p.y1 + 1,
        },
        FRAME,
    );
    c.fill(
        Rect {
            x0: p.x0 - 1,
            y0: p.y0,
            x1: p.x0,
            y1: p.y1,
        },
        FRAME,
    );
    c.fill(
        Rect {
            x0: p.x1,
            y0: p.y0,
            x1: p.x1 + 1,
            y1: p.y1,
        },
        FRAME,
    );
    let cap = (font::ASCENT * TEXT_SCALE) as i64;
    for (&x, label) in xt.iter().zip(&xl) {
        let px = l.px(x).round() as i64;
        c.fill(
            Rect {
                x0: px,
                y0: p.y1 + 1,
                x1: px + 1,
                y1: p.y1 + 1 + TICK_LEN,
            },
            FRAME,
        );
        let w = text_width(label, TEXT_SCALE) as i64;
        c.text(label, px - w / 2, p.y1 + 1 + TICK_LEN + 6, TEXT_SCALE, INK);
    }
    for &y in &yt {
        let py = l.py(y).round() as i64;
        c.fill(
            Rect {
                x0: p.x0 - 1 - TICK_LEN,
                y0: py,
                x1: p.x0 - 1,
                y1: py + 1,
            },
            FRAME,
        );
        let label = format!("{y:.1}");
        let w = text_width(&label, TEXT_SCALE) as i64;
        c.text(
            &label,
            p.x0 - 1 - TICK_LEN - 8 - w,
            py - cap / 2,
            TEXT_SCALE,
            INK,
        );
    }

    // Axis labels.
    let th = text_height(TEXT_SCALE) as i64;
    let xlabel = "environment steps";
    let w = text_width(xlabel, TEXT_SCALE) as i64;
    c.text(
        xlabel,
        (p.x0 + p.x1) / 2 - w / 2,
        HEIGHT as i64 - 12 - th,
        TEXT_SCALE,
        INK,
    );
    let ylabel = "success rate";
    let w = text_width(ylabel, TEXT_SCALE) as i64;
    c.text_up(ylabel, 14, (p.y0 + p.y1) / 2 - w / 2, TEXT_SCALE, INK);

    // Title, centred on the image.
    let mut scale = TITLE_SCALE;
    if text_width(title, scale) + 24 > WIDTH {
        scale = TEXT_SCALE;
    }
    let max_chars = (WIDTH - 24) / (font::ADVANCE * scale);
    let title = truncate(title, max_chars);
    let w = text_width(&title, scale) as i64;
    c.text(&title, WIDTH as i64 / 2 - w / 2, 14, scale, INK);

    // Legend, right of the plot; rows past the plot's height are summarised.
    let rows = ((p.y1 - p.y0 - 16) / LEGEND_ROW).max(1) as usize;
    let (shown, hidden) = if entries.len() > rows {
        (rows - 1, entries.len() - (rows - 1))
    } else {
        (entries.len(), 0)
    };
    let box_h = (shown + usize::from(hidden > 0)) as i64 * LEGEND_ROW + 12;
    let b = Rect {
        x0: l.legend_x,
        y0: p.y0,
        x1: l.legend_x + l.legend_w,
        y1: p.y0 + box_h,
    };
    c.fill(b, LEGEND_BORDER);
    c.fill(
        Rect {
            x0: b.x0 + 1,
            y0: b.y0 + 1,
            x1: b.x1 - 1,
            y1: b.y1 - 1,
        },
        WHITE,
    );
    for (k, e) in entries.iter().take(shown).enumerate() {
        let top = b.y0 + 6 + k as i64 * LEGEND_ROW;
        let mid = (top + 3 + cap / 2) as f64 + 0.5;
        let sx = (b.x0 + 10 + e.indent) as f64;
        if e.band {
            let sy = mid as i64;
            c.fill(
                Rect {
                    x0: sx as i64,
                    y0: sy - 7,
                    x1: sx as i64 + SWATCH,
                    y1: sy + 7,
                },
                band_colour(e.colour),
            );
        }
        let swatch = Rect {
            x0: b.x0,
            y0: top,
            x1: b.x1,
            y1: top + LEGEND_ROW,
        };
        c.polyline(
            &[(sx, mid), (sx + SWATCH as f64, mid)],
            e.width,
            e.colour,
            swatch,
        );
        c.text(
            &e.text,
            b.x0 + 10 + e.indent + SWATCH + 8,
            top + 3,
            TEXT_SCALE,
            INK,
        );
    }
    if hidden > 0 {
        let top = b.y0 + 6 + shown as i64 * LEGEND_ROW;
        c.text(
            &format!("+{hidden} more"),
            b.x0 + 10,
            top + 3,
            TEXT_SCALE,
            INK,
        );
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::CurvePoint;

    fn curve(pts: &[(u64, f64)]) -> Curve {
        Curve {
            points: pts
                .iter()
                .map(|&(env_steps, success_rate)| CurvePoint {
                    env_steps,
                    success_rate,
                    mean_return: 0.0,
                    weight_version: 0,
                    wall_time_s: 0.0,
                    agent: 0,
                })
                .collect(),
        }
    }

    /// Decodes the PNG at `path` into (width, height, RGB bytes).
    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Rows of the pixels of exactly `colour` inside `r`.
    fn rows_of(img: &[u8], r: Rect, colour: Rgb) -> Vec<i64> {
        let mut rows = Vec::new();
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let i = (y as usize * WIDTH + x as usize) * 3;
                if img[i..i + 3] == colour {
                    rows.push(y);
                }
            }
        }
        rows
    }

    fn ramp(scale: f64) -> Curve {
        curve(
            &(0..=10)
                .map(|k| (k * 10_000, scale * k as f64 / 10.0))
                .collect::<Vec<_>>(),
        )
    }

    #[test]
    fn writes_a_png_of_the_expected_size_with_the_line_colour_in_the_plot() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("curve.png");
        let curves = vec![("run-a".to_owned(), ramp(1.0))];
        render_png(&curves, false, &out, "one run").unwrap();
        let (w, h, img) = decode(&out);
        assert_eq!((w as usize, h as usize), (WIDTH, HEIGHT));
        let plot = layout(&[Series {
            label: "run-a".into(),
            runs: curves,
            mean: false,
        }])
        .plot;
        let rows = rows_of(&img, plot, PALETTE[0]);
        assert!(rows.len() > 300, "only {} line pixels", rows.len());
        // A rising ramp spans the plot from bottom to top.
        let (lo, hi) = (*rows.iter().min().unwrap(), *rows.iter().max().unwrap());
        assert!(
            lo < plot.y0 + 40 && hi > plot.y1 - 40,
            "rows {lo}..{hi} in {plot:?}"
        );
    }

    #[test]
    fn success_one_is_drawn_at_the_top_and_zero_at_the_bottom() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("p.png");
        let flat = |y| curve(&[(0, y), (5_000, y), (20_000, y)]);
        let curves = vec![
            ("always".to_owned(), flat(1.0)),
            ("never".to_owned(), flat(0.0)),
        ];
        render_png(&curves, false, &out, "top and bottom").unwrap();
        let (_, _, img) = decode(&out);
        let series: Vec<Series> = curves
            .iter()
            .map(|(n, c)| Series {
                label: n.clone(),
                runs: vec![(n.clone(), c.clone())],
                mean: false,
            })
            .collect();
        let l = layout(&series);
        let (top, bottom) = (l.py(1.0), l.py(0.0));
        let ones = rows_of(&img, l.plot, PALETTE[0]);
        let zeros = rows_of(&img, l.plot, PALETTE[1]);
        assert!(ones.len() > 200 && zeros.len() > 200);
        assert!(
            ones.iter().all(|&y| (y as f64 - top).abs() < 3.0),
            "{ones:?} vs {top}"
        );
        assert!(
            zeros.iter().all(|&y| (y as f64 - bottom).abs() < 3.0),
            "{zeros:?} vs {bottom}"
        );
        assert!(top < l.plot.y0 as f64 + 30.0 && bottom > l.plot.y1 as f64 - 30.0);
    }

    #[test]
    fn mean_of_three_seeds_draws_the_band() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("m.png");
        let curves: Vec<(String, Curve)> = [0.6, 0.8, 1.0]
            .iter()
            .enumerate()
            .map(|(i, &s)| (format!("seed{i}"), ramp(s)))
            .collect();
        render_png(&curves, true, &out, "three seeds").unwrap();
        let (_, _, img) = decode(&out);
        let plot = layout(&[Series {
            label: "mean".into(),
            runs: curves.clone(),
            mean: true,
        }])
        .plot;
        let band = rows_of(&img, plot, band_colour(PALETTE[0]));
        assert!(band.len() > 500, "only {} band pixels", band.len());
        assert!(
            rows_of(&img, plot, PALETTE[0]).len() > 300,
            "mean line missing"
        );

        // Without --mean there is no band.
        render_png(&curves, false, &out, "three runs").unwrap();
        let (_, _, img) = decode(&out);
        assert!(rows_of(&img, plot, band_colour(PALETTE[0])).len() < 20);
    }

    #[test]
    fn empty_and_single_point_curves_render() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("e.png");
        let curves = vec![
            ("empty".to_owned(), Curve::default()),
            ("one".to_owned(), curve(&[(0, 0.5)])),
        ];
        render_png(&curves, false, &out, "").unwrap();
        render_png(&curves, true, &out, "").unwrap();
        assert!(matches!(
            render_png(&[], false, &out, "x"),
            Err(PlotError::Invalid(_))
        ));
        let err = render_png(&curves, false, &dir.path().join("no/such/dir.png"), "x").unwrap_err();
        assert!(
            !err.is_input() && err.to_string().contains("dir.png"),
            "{err}"
        );
    }

    #[test]
    fn tick_labels_use_suffixes_and_do_not_crowd() {
        assert_eq!(nice_step(0.17), 0.2);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(step_labels(&[0.0, 2e5, 4e5], 2e5), ["0", "200k", "400k"]);
        assert_eq!(
            step_labels(&[0.0, 5e5, 1e6, 1.5e6], 5e5),
            ["0", "0.5M", "1.0M", "1.5M"]
        );
        assert_eq!(step_labels(&[0.0, 20.0], 20.0), ["0", "20"]);
        let (ticks, labels) = x_ticks(1.03e6, 500.0);
        assert_eq!(ticks.len(), labels.len());
        assert!(ticks.len() >= 3 && ticks.len() <= 8, "{labels:?}");
        assert!(*ticks.last().unwrap() <= 1.03e6);
    }
}
