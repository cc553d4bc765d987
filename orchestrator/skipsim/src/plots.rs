//! Plots of a rock-skipping run (PNG and SVG, plotters): the rock's path in the x-z plane with
//! the water surface and each contact, the speed around the release against the plan, the
//! phase timeline, and the joint positions and velocities against their limits.
//!
//! Text is drawn with ab_glyph from a TrueType font read at run time (DejaVu Sans, Debian's
//! fonts-dejavu-core, which the scripts install), so that no system font library is needed to
//! build; without the font the plots are skipped with a message.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use models::N_JOINTS;
use plotters::prelude::*;

use cosim::master::Record;
use cosim::record::{Columns, pick};

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

fn font() -> Result<(), String> {
    FONT.get_or_init(|| {
        let path = FONT_PATHS
            .iter()
            .find(|p| Path::new(p).is_file())
            .ok_or("no DejaVu Sans font (Debian package fonts-dejavu-core)")?;
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
        // registered once for the process
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{path}: not a usable font"))
    })
    .clone()
}

/// One line series.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// A chart: title, axis labels, series, horizontal reference lines (value, label), marked
/// points (label, points).
pub struct Chart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series>,
    pub hlines: Vec<(f64, String)>,
    pub marks: Vec<(String, Vec<(f64, f64)>)>,
    pub equal_aspect: bool,
    /// Names of y values (an enumeration's items): when given, the y axis is labelled with
    /// them at their values and nothing else.
    pub y_names: Vec<(f64, String)>,
}

fn bounds(c: &Chart) -> ((f64, f64), (f64, f64)) {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    let all = c
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .chain(c.marks.iter().flat_map(|m| m.1.iter()));
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            xs = (xs.0.min(x), xs.1.max(x));
            ys = (ys.0.min(y), ys.1.max(y));
        }
    }
    for (y, _) in &c.hlines {
        ys = (ys.0.min(*y), ys.1.max(*y));
    }
    let pad = |(a, b): (f64, f64)| {
        if !a.is_finite() {
            return (0.0, 1.0);
        }
        let d = ((b - a) * 0.05).max(1e-6);
        (a - d, b + d)
    };
    (pad(xs), pad(ys))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    c: &Chart,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let ((x0, x1), (mut y0, mut y1)) = bounds(c);
    if c.equal_aspect {
        // the same metres per pixel on both axes (the plot area is about 860 x 440)
        let need = (x1 - x0) * 440.0 / 860.0;
        if need > y1 - y0 {
            let mid = 0.5 * (y0 + y1);
            y0 = mid - 0.5 * need;
            y1 = mid + 0.5 * need;
        }
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(c.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(if c.y_names.is_empty() { 60 } else { 90 })
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    let name_of = |y: &f64| {
        c.y_names
            .iter()
            .find(|(v, _)| (v - y).abs() < 1e-6)
            .map_or(String::new(), |(_, n)| n.clone())
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(c.x_label)
        .y_desc(c.y_label)
        .label_style(("sans-serif", 14));
    if !c.y_names.is_empty() {
        mesh.y_labels(2 * c.y_names.len() + 1)
            .y_label_formatter(&name_of);
    }
    mesh.draw().map_err(e)?;
    for (y, label) in &c.hlines {
        chart
            .draw_series(LineSeries::new(
                [(x0, *y), (x1, *y)],
                ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1),
            ))
            .map_err(e)?
            .label(label.clone())
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.5)));
    }
    for (i, s) in c.series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                ShapeStyle::from(&color).stroke_width(2),
            ))
            .map_err(e)?
            .label(s.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 16, y)],
                    ShapeStyle::from(&color).stroke_width(2),
                )
            });
    }
    for (label, pts) in &c.marks {
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 5, RED.filled())))
            .map_err(e)?
            .label(label.clone())
            .legend(|(x, y)| Circle::new((x + 8, y), 5, RED.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `stem.png` and `stem.svg`.
pub fn write(dir: &Path, stem: &str, c: &Chart) -> Result<Vec<PathBuf>, String> {
    pair(dir, stem, |png, svg| {
        draw(BitMapBackend::new(png, (960, 540)).into_drawing_area(), c)?;
        draw(SVGBackend::new(svg, (960, 540)).into_drawing_area(), c)
    })
}

/// `stem.png` and `stem.svg` in `dir`, drawn by `paint` into temporary files beside them
/// (with the extensions the backends need) and renamed: a plot appears whole or not at all.
fn pair(
    dir: &Path,
    stem: &str,
    paint: impl FnOnce(&Path, &Path) -> Result<(), String>,
) -> Result<Vec<PathBuf>, String> {
    font()?;
    let pid = std::process::id();
    let finals = [
        dir.join(format!("{stem}.png")),
        dir.join(format!("{stem}.svg")),
    ];
    let tmps = [
        dir.join(format!(".{stem}.{pid}.tmp.png")),
        dir.join(format!(".{stem}.{pid}.tmp.svg")),
    ];
    let painted = paint(&tmps[0], &tmps[1]).and_then(|()| {
        for (t, f) in tmps.iter().zip(&finals) {
            std::fs::rename(t, f).map_err(|e| format!("{}: {e}", f.display()))?;
        }
        Ok(())
    });
    if painted.is_err() {
        for t in &tmps {
            let _ = std::fs::remove_file(t);
        }
    }
    painted.map(|()| finals.to_vec())
}

fn series(rec: &Record, x: Option<usize>, y: usize, from: usize, to: usize) -> Vec<(f64, f64)> {
    (from..to)
        .map(|i| {
            let r = rec.row(i);
            (x.map_or(rec.times[i], |c| r[c]), r[y])
        })
        .collect()
}

/// The rock-skipping plots of a run (those whose columns were recorded).
pub fn rockskip(
    dir: &Path,
    rec: &Record,
    report: &crate::report::Rockskip,
    phase_names: &[(f64, String)],
    limits: &[models::Limits; N_JOINTS],
) -> Result<Vec<PathBuf>, String> {
    let n = rec.times.len();
    let mut written = Vec::new();
    let release_i = report
        .release_time_s
        .and_then(|t| rec.times.iter().position(|&x| x >= t));
    // the rock's path after the release, x-z, water surface and contacts
    if let (Some(px), Some(pz), Some(r)) = (
        rec.column("arm.rock.p[1]"),
        rec.column("arm.rock.p[3]"),
        release_i,
    ) {
        let from = r.saturating_sub(50);
        let path = series(rec, Some(px), pz, from, n);
        let x_end = path.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        let x_start = path.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
        let contacts: Vec<(f64, f64)> = report
            .contacts
            .as_ref()
            .map(|a| {
                a.iter()
                    .map(|c| {
                        let t = c.t_s;
                        let i = rec.times.iter().position(|&x| x >= t).unwrap_or(n - 1);
                        (rec.row(i)[px], rec.row(i)[pz])
                    })
                    .collect()
            })
            .unwrap_or_default();
        written.extend(write(
            dir,
            "rock_path",
            &Chart {
                title: &format!(
                    "rock path after the release: {} skips, {:.2} m",
                    report.skips.unwrap_or(0),
                    report.distance_m.unwrap_or(f64::NAN)
                ),
                x_label: "x (m)",
                y_label: "z (m)",
                series: vec![
                    Series {
                        name: "rock centre".into(),
                        points: path,
                    },
                    Series {
                        name: "water surface".into(),
                        points: vec![(x_start, 0.0), (x_end, 0.0)],
                    },
                ],
                hlines: vec![],
                marks: vec![("water contacts".into(), contacts)],
                equal_aspect: true,
                y_names: vec![],
            },
        )?);
    }
    // speed around the release against the plan
    if let (Some(vc), Some(r)) = (rec.vector::<3>("arm.rock.v"), release_i) {
        let (from, to) = (r.saturating_sub(600), (r + 200).min(n));
        let speed: Vec<(f64, f64)> = (from..to)
            .map(|i| {
                let [vx, vy, vz] = pick(rec.row(i), &vc);
                (rec.times[i], (vx * vx + vy * vy + vz * vz).sqrt())
            })
            .collect();
        let planned = report.release_planned_mps.unwrap_or(f64::NAN);
        written.extend(write(
            dir,
            "release",
            &Chart {
                title: &format!(
                    "rock speed through the throw: planned {planned:.3} m/s, achieved {:.3} m/s",
                    report.release_achieved_mps.unwrap_or(f64::NAN)
                ),
                x_label: "t (s)",
                y_label: "|v| (m/s)",
                series: vec![Series {
                    name: "rock speed".into(),
                    points: speed,
                }],
                hlines: vec![(planned, "planned release speed".into())],
                marks: vec![(
                    "release".into(),
                    vec![(
                        report.release_time_s.unwrap_or(f64::NAN),
                        report.release_achieved_mps.unwrap_or(f64::NAN),
                    )],
                )],
                equal_aspect: false,
                y_names: vec![],
            },
        )?);
    }
    // phase timeline
    if let Some(ph) = rec.column("planner.phase") {
        written.extend(write(
            dir,
            "phases",
            &Chart {
                title: "planner phase",
                x_label: "t (s)",
                y_label: "",
                series: vec![Series {
                    name: "phase".into(),
                    points: series(rec, None, ph, 0, n),
                }],
                hlines: vec![],
                marks: vec![],
                equal_aspect: false,
                y_names: phase_names.to_vec(),
            },
        )?);
    }
    // joints against their limits
    if let (Some(q), Some(qd)) = (
        rec.vector::<N_JOINTS>("arm.q"),
        rec.vector::<N_JOINTS>("arm.qd"),
    ) {
        let norm_series =
            |cols: [usize; N_JOINTS], scale: &dyn Fn(usize) -> f64, what: &str| -> Vec<Series> {
                (0..N_JOINTS)
                    .map(|j| Series {
                        name: format!("{what} {}", j + 1),
                        points: (0..n)
                            .step_by(5)
                            .map(|i| (rec.times[i], rec.row(i)[cols[j]] / scale(j)))
                            .collect(),
                    })
                    .collect()
            };
        let pos = |j: usize| {
            let l = &limits[j];
            if rec_range_centered(l) {
                l.upper
            } else {
                0.5 * (l.upper - l.lower)
            }
        };
        written.extend(write(
            dir,
            "joint_positions",
            &Chart {
                title: "joint positions / their limits (published position limits at +-1)",
                x_label: "t (s)",
                y_label: "q / q_max",
                series: norm_series(q, &pos, "joint"),
                hlines: vec![(1.0, "limit".into()), (-1.0, "limit".into())],
                marks: vec![],
                equal_aspect: false,
                y_names: vec![],
            },
        )?);
        written.extend(write(
            dir,
            "joint_velocities",
            &Chart {
                title: "joint velocities / their limits (published velocity limits at +-1)",
                x_label: "t (s)",
                y_label: "qd / qd_max",
                series: norm_series(qd, &|j| limits[j].velocity, "joint"),
                hlines: vec![(1.0, "limit".into()), (-1.0, "limit".into())],
                marks: vec![],
                equal_aspect: false,
                y_names: vec![],
            },
        )?);
    }
    Ok(written)
}

/// The iiwa's position limits are symmetric: q / upper is the fraction of the range.
fn rec_range_centered(l: &models::Limits) -> bool {
    (l.upper + l.lower).abs() < 1e-9
}

/// Groups of a numeric column: its distinct values when there are at most `max`, otherwise
/// `max` equal bins. Returns the group centres and each row's group.
fn groups(values: &[Option<f64>], max: usize) -> (Vec<f64>, Vec<Option<usize>>) {
    let mut distinct: Vec<f64> = values.iter().flatten().copied().collect();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1.0));
    if distinct.len() <= max {
        let idx = values
            .iter()
            .map(|v| {
                v.and_then(|x| {
                    distinct
                        .iter()
                        .position(|d| (x - d).abs() <= 1e-9 * d.abs().max(1.0))
                })
            })
            .collect();
        return (distinct, idx);
    }
    let (lo, hi) = (distinct[0], *distinct.last().expect("values"));
    let w = (hi - lo) / max as f64;
    let centres = (0..max).map(|i| lo + (i as f64 + 0.5) * w).collect();
    let idx = values
        .iter()
        .map(|v| v.map(|x| (((x - lo) / w) as usize).min(max - 1)))
        .collect();
    (centres, idx)
}

fn first_column(t: &crate::sweep::Table, names: &[&str]) -> Option<(String, Vec<Option<f64>>)> {
    names
        .iter()
        .find_map(|n| crate::sweep::column(t, n).map(|c| (n.to_string(), c)))
}

/// Mean of `y` per group of `x` (groups without a value left out).
fn means(
    xc: &[f64],
    xi: &[Option<usize>],
    y: &[Option<f64>],
    keep: impl Fn(usize) -> bool,
) -> Vec<(f64, f64)> {
    let mut sum = vec![(0.0, 0usize); xc.len()];
    for (r, (g, v)) in xi.iter().zip(y).enumerate() {
        if let (Some(g), Some(v)) = (g, v)
            && keep(r)
        {
            sum[*g].0 += v;
            sum[*g].1 += 1;
        }
    }
    xc.iter()
        .zip(&sum)
        .filter(|(_, s)| s.1 > 0)
        .map(|(x, s)| (*x, s.0 / s.1 as f64))
        .collect()
}

/// A column to draw one line per group of: its values, the most groups, a group's label.
type LinesBy<'a> = (&'a [Option<f64>], usize, &'a dyn Fn(f64) -> String);

/// Mean skips against `x` (in up to `x_groups` groups), one line per group of `by`, or one
/// line of the mean.
fn skip_lines(
    x: &[Option<f64>],
    x_groups: usize,
    by: Option<LinesBy>,
    skips: &[Option<f64>],
    ok: &dyn Fn(usize) -> bool,
) -> Vec<Series> {
    let (xc, xi) = groups(x, x_groups);
    match by {
        Some((b, n, label)) => {
            let (bc, bi) = groups(b, n);
            bc.iter()
                .enumerate()
                .map(|(g, centre)| Series {
                    name: label(*centre),
                    points: means(&xc, &xi, skips, |r| ok(r) && bi[r] == Some(g)),
                })
                .filter(|s| !s.points.is_empty())
                .collect()
        }
        None => vec![Series {
            name: "mean".into(),
            points: means(&xc, &xi, skips, ok),
        }],
    }
}

/// The plots of a sweep table: skips against the release speed per attack angle, skips
/// against the release height, skips and the attack angle at the first contact against the
/// requested spin, and a speed x attack heat map of the mean skips, for the factors the
/// table has (planner.release.* or launch.*). Throws without a result (no throw,
/// failed) are left out.
pub fn sweep(dir: &Path, t: &crate::sweep::Table) -> Result<Vec<PathBuf>, String> {
    let Some(skips) = crate::sweep::column(t, "skips") else {
        return Ok(Vec::new());
    };
    let status = t.column("status");
    let ok = |r: usize| {
        status.is_none_or(|s| {
            crate::run::Status::from_name(&t.rows[r][s]) == Some(crate::run::Status::Ok)
        })
    };
    let speed = first_column(t, &["planner.release.speed", "launch.speed"]);
    // the planner's attack in radians (an FMU parameter), the launcher's in degrees
    let attack = first_column(t, &["planner.release.attack"]).or_else(|| {
        first_column(t, &["launch.attack_deg"])
            .map(|(n, a)| (n, a.into_iter().map(|x| x.map(f64::to_radians)).collect()))
    });
    let height = first_column(t, &["planner.release.height", "launch.height"]);
    let mut files = Vec::new();
    let degrees = |a: f64| format!("attack {:.1} deg", a.to_degrees());
    let mps = |v: f64| format!("{v:.2} m/s");
    if let Some((sname, s)) = &speed {
        let by = attack
            .as_ref()
            .map(|(_, a)| (a.as_slice(), 10, &degrees as &dyn Fn(f64) -> String));
        files.extend(write(
            dir,
            "skips_vs_speed",
            &Chart {
                title: "Skips against the requested release speed",
                x_label: &format!("{sname} (m/s)"),
                y_label: "mean skips",
                series: skip_lines(s, 12, by, &skips, &ok),
                hlines: Vec::new(),
                marks: Vec::new(),
                equal_aspect: false,
                y_names: vec![],
            },
        )?);
    }
    if let Some((hname, h)) = &height {
        let by = speed
            .as_ref()
            .map(|(_, s)| (s.as_slice(), 5, &mps as &dyn Fn(f64) -> String));
        files.extend(write(
            dir,
            "skips_vs_height",
            &Chart {
                title: "Skips against the release height",
                x_label: &format!("{hname} (m)"),
                y_label: "mean skips",
                series: skip_lines(h, 12, by, &skips, &ok),
                hlines: Vec::new(),
                marks: Vec::new(),
                equal_aspect: false,
                y_names: vec![],
            },
        )?);
    }
    // spin: the planner's request in rad/s, plotted in rev/s (a person reads those)
    let spin = first_column(t, &["planner.release.spin"])
        .map(|(_, w)| -> Vec<Option<f64>> {
            w.into_iter()
                .map(|x| x.map(|w| w / std::f64::consts::TAU))
                .collect()
        })
        .filter(|w| groups(w, usize::MAX).0.len() > 1);
    if let Some(w) = &spin {
        let by = attack
            .as_ref()
            .map(|(_, a)| (a.as_slice(), 10, &degrees as &dyn Fn(f64) -> String));
        let first = crate::sweep::column(t, "first_attack_angle_deg");
        let charts = [
            (
                "skips_vs_spin",
                "Skips against the requested spin",
                "mean skips",
                Some(&skips),
            ),
            (
                "attack_vs_spin",
                "Attack angle at the first contact against the requested spin",
                "mean attack angle at the first contact (deg)",
                first.as_ref(),
            ),
        ];
        for (stem, title, y_label, values) in charts {
            let Some(values) = values else { continue };
            files.extend(write(
                dir,
                stem,
                &Chart {
                    title,
                    x_label: "planner.release.spin (rev/s)",
                    y_label,
                    series: skip_lines(w, 12, by, values, &ok),
                    hlines: Vec::new(),
                    marks: Vec::new(),
                    equal_aspect: false,
                    y_names: vec![],
                },
            )?);
        }
    }
    if let (Some((sname, s)), Some((aname, a))) = (&speed, &attack) {
        let (sc, si) = groups(s, 16);
        let (ac, ai) = groups(a, 16);
        let mut cells = vec![vec![(0.0, 0usize); ac.len()]; sc.len()];
        for r in 0..t.rows.len() {
            if let (Some(i), Some(j), Some(k)) = (si[r], ai[r], skips[r])
                && ok(r)
            {
                cells[i][j].0 += k;
                cells[i][j].1 += 1;
            }
        }
        let heat = Heat {
            title: "Mean skips: release speed x attack angle",
            x_label: format!("{sname} (m/s)"),
            y_label: format!("{aname} (deg)"),
            x: sc,
            y: ac.iter().map(|a| a.to_degrees()).collect(),
            cells: cells
                .iter()
                .map(|row| {
                    row.iter()
                        .map(|c| (c.1 > 0).then(|| c.0 / c.1 as f64))
                        .collect()
                })
                .collect(),
        };
        files.extend(write_heat(dir, "skips_heatmap", &heat)?);
    }
    Ok(files)
}

/// A heat map: cell (i, j) at x[i], y[j]; `None` cells are grey.
pub struct Heat<'a> {
    pub title: &'a str,
    pub x_label: String,
    pub y_label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub cells: Vec<Vec<Option<f64>>>,
}

fn edges(c: &[f64]) -> Vec<f64> {
    if c.len() == 1 {
        return vec![c[0] - 0.5, c[0] + 0.5];
    }
    let mut e = vec![c[0] - 0.5 * (c[1] - c[0])];
    for w in c.windows(2) {
        e.push(0.5 * (w[0] + w[1]));
    }
    let n = c.len();
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

fn draw_heat<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    h: &Heat,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (xe, ye) = (edges(&h.x), edges(&h.y));
    let vmax = h
        .cells
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, v| m.max(*v))
        .max(1.0);
    let (main, bar) = root.split_horizontally(860);
    let mut chart = ChartBuilder::on(&main)
        .caption(h.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(
            xe[0]..*xe.last().expect("edges"),
            ye[0]..*ye.last().expect("edges"),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(h.x_label.as_str())
        .y_desc(h.y_label.as_str())
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let colour = |v: f64| ViridisRGB::get_color_normalized(v, 0.0, vmax);
    for (i, row) in h.cells.iter().enumerate() {
        for (j, c) in row.iter().enumerate() {
            let style = match c {
                Some(v) => colour(*v).filled(),
                None => RGBColor(200, 200, 200).filled(),
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(xe[i], ye[j]), (xe[i + 1], ye[j + 1])],
                    style,
                )))
                .map_err(e)?;
            if let Some(v) = c {
                let text_colour = if *v > 0.6 * vmax { BLACK } else { WHITE };
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{v:.1}"),
                        (h.x[i], h.y[j]),
                        ("sans-serif", 12).into_font().color(&text_colour),
                    )))
                    .map_err(e)?;
            }
        }
    }
    // colour bar
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(52)
        .margin_right(40)
        .y_label_area_size(30)
        .build_cartesian_2d(0.0..1.0, 0.0..vmax)
        .map_err(e)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    let n = 50;
    cb.draw_series((0..n).map(|k| {
        let a = vmax * k as f64 / n as f64;
        let b = vmax * (k + 1) as f64 / n as f64;
        Rectangle::new([(0.0, a), (1.0, b)], colour(0.5 * (a + b)).filled())
    }))
    .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `stem.png` and `stem.svg` of a heat map.
pub fn write_heat(dir: &Path, stem: &str, h: &Heat) -> Result<Vec<PathBuf>, String> {
    pair(dir, stem, |png, svg| {
        draw_heat(BitMapBackend::new(png, (960, 540)).into_drawing_area(), h)?;
        draw_heat(SVGBackend::new(svg, (960, 540)).into_drawing_area(), h)
    })
}

/// The convergence plot: relative distance error against the number of communication steps,
/// both on log10 axes, for fixed and adaptive stepping and event location.
pub fn convergence(
    dir: &Path,
    fixed: &[(f64, f64)],
    adaptive: &[(f64, f64)],
    events: &[(f64, f64)],
) -> Result<Vec<PathBuf>, String> {
    let log = |p: &[(f64, f64)]| -> Vec<(f64, f64)> {
        p.iter().map(|(x, y)| (x.log10(), y.log10())).collect()
    };
    write(
        dir,
        "convergence",
        &Chart {
            title: "Co-simulation error against its cost (launcher, 6 m/s)",
            x_label: "log10 of the communication steps (event location's trial steps included)",
            y_label: "log10 |distance error| (relative to RK4)",
            series: vec![
                Series {
                    name: "fixed step".into(),
                    points: log(fixed),
                },
                Series {
                    name: "adaptive".into(),
                    points: log(adaptive),
                },
                Series {
                    name: "event location, 1 ms step".into(),
                    points: log(events),
                },
            ],
            hlines: vec![(-2.0, "1 %".into())],
            marks: Vec::new(),
            equal_aspect: false,
            y_names: vec![],
        },
    )
}

/// The least speed that skips against the attack angle, per water model.
pub fn clanet(dir: &Path, models: &[(String, Vec<(f64, f64)>)]) -> Result<Vec<PathBuf>, String> {
    write(
        dir,
        "clanet",
        &Chart {
            title: "Least speed that skips: Clanet's disc (r 2.5 cm, 2.75 mm Al, 65 rev/s, impact 20 deg)",
            x_label: "attack angle (deg)",
            y_label: "least skipping speed (m/s)",
            series: models
                .iter()
                .map(|(n, p)| Series {
                    name: n.clone(),
                    points: p.clone(),
                })
                .collect(),
            hlines: vec![(2.5, "Clanet et al. 2004: about 2.5 m/s at 20 deg".into())],
            marks: Vec::new(),
            equal_aspect: false,
            y_names: vec![],
        },
    )
}

/// `skipsim experiments`: the least speed that skips against the attack angle, with the
/// measured points (Clanet et al. 2004: 2.5 m/s at 20 deg; Rosellini et al. 2005: 2.6 m/s).
pub fn experiments(
    dir: &Path,
    curves: &[(String, Vec<(f64, f64)>)],
) -> Result<Vec<PathBuf>, String> {
    write(
        dir,
        "least_speed",
        &Chart {
            title: "Least speed that skips, Clanet's disc (R 2.5 cm, 2.75 mm Al, 65 rev/s, impact 20 deg)",
            x_label: "attack angle (deg)",
            y_label: "least skipping speed (m/s)",
            series: curves
                .iter()
                .map(|(n, p)| Series {
                    name: n.clone(),
                    points: p.clone(),
                })
                .collect(),
            hlines: Vec::new(),
            marks: vec![
                (
                    "measured: no skip at 45 deg up to 5 m/s (Clanet et al. 2004, as reported)"
                        .into(),
                    vec![(45.0, 5.0)],
                ),
                (
                    "measured: Clanet et al. 2004 (2.5 m/s)".into(),
                    vec![(20.0, 2.5)],
                ),
                (
                    "measured: Rosellini et al. 2005, Fig. 6b (2.6 m/s)".into(),
                    vec![(20.0, 2.6)],
                ),
            ],
            equal_aspect: false,
            y_names: vec![],
        },
    )
}

/// `skipsim spin`: the attack angle error at the first contact and the skips against the
/// spin, one line per force point.
pub fn spin(dir: &Path, rows: &[crate::accuracy::SpinRow]) -> Result<Vec<PathBuf>, String> {
    let line = |point: &str, y: fn(&crate::accuracy::SpinRow) -> f64| Series {
        name: format!("force at the {point}"),
        points: rows
            .iter()
            .filter(|r| r.point == point)
            .map(|r| (r.spin_rev, y(r)))
            .collect(),
    };
    let mut files = write(
        dir,
        "spin_attack",
        &Chart {
            title: "Default throw (tumbling 0.3 rad/s): attack angle at and in the first contact",
            x_label: "spin (rev/s)",
            y_label: "attack angle (deg)",
            series: vec![
                // the flight to the first contact is the same for both force points
                Series {
                    name: "error at the first contact (attack - the release's 15 deg)".into(),
                    ..line("com", |r| r.attack_error_deg)
                },
                Series {
                    name: "largest change in the first contact, force at the com".into(),
                    ..line("com", |r| r.first_swing_deg)
                },
                Series {
                    name: "largest change in the first contact, force at the centroid".into(),
                    ..line("centroid", |r| r.first_swing_deg)
                },
            ],
            hlines: vec![(0.0, "no error".into())],
            marks: Vec::new(),
            equal_aspect: false,
            y_names: vec![],
        },
    )?;
    files.extend(write(
        dir,
        "spin_skips",
        &Chart {
            title: "Default throw (tumbling 0.3 rad/s): skips against spin",
            x_label: "spin (rev/s)",
            y_label: "skips",
            series: vec![
                line("com", |r| f64::from(r.skips)),
                line("centroid", |r| f64::from(r.skips)),
            ],
            hlines: Vec::new(),
            marks: Vec::new(),
            equal_aspect: false,
            y_names: vec![],
        },
    )?);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(spins_rad_s: &[f64]) -> crate::sweep::Table {
        let header = [
            "planner.release.spin",
            "status",
            "skips",
            "first_attack_angle_deg",
        ]
        .map(String::from)
        .to_vec();
        let rows = spins_rad_s
            .iter()
            .enumerate()
            .map(|(k, w)| {
                vec![
                    w.to_string(),
                    "ok".into(),
                    (k % 2).to_string(),
                    (15.0 + k as f64).to_string(),
                ]
            })
            .collect();
        crate::sweep::Table { header, rows }
    }

    #[test]
    fn a_sweep_over_spin_plots_skips_and_the_attack_angle_against_it_in_rev_per_s() {
        let tau = std::f64::consts::TAU;
        let dir = tempfile::tempdir().unwrap();
        let files = sweep(dir.path(), &table(&[0.0, 5.0 * tau, 10.0 * tau])).unwrap();
        for stem in ["skips_vs_spin", "attack_vs_spin"] {
            assert!(dir.path().join(format!("{stem}.png")).is_file(), "{stem}");
            assert!(dir.path().join(format!("{stem}.svg")).is_file(), "{stem}");
        }
        assert_eq!(files.len(), 4, "{files:?}");
        // the levels as a person reads them
        let w = first_column(&table(&[0.0, 5.0 * tau]), &["planner.release.spin"])
            .unwrap()
            .1;
        let (levels, _) = groups(
            &w.iter().map(|x| x.map(|w| w / tau)).collect::<Vec<_>>(),
            usize::MAX,
        );
        assert_eq!(levels, [0.0, 5.0]);
        // one level: nothing to plot against
        let dir = tempfile::tempdir().unwrap();
        assert!(sweep(dir.path(), &table(&[3.0, 3.0])).unwrap().is_empty());
    }
}
