//! The comparison table: every method's metrics (BRIEF §3) for the analysed window or the
//! whole clip, the best in each column marked among the methods that use no ground truth.

use egui::{Color32, RichText};

use super::model::MethodRun;
use super::style::method_color;
use crate::estimate::probtri::StageTimes;
use crate::estimate::Method;
use crate::eval::{EvalReport, Figure, MethodReport, FAILURE_DEG};

struct Column {
    /// What it shows; an error against ground-truth cameras ([`Figure::needs_truth`]) is left
    /// out of the tables of a scene without them, where it would read n/a on every row.
    figure: Figure,
    title: &'static str,
    /// What the column measures (BRIEF §3), shown on hover.
    help: &'static str,
    digits: usize,
    /// Among the overview's few columns ([`Columns::Overview`]), and for which scenes.
    overview: Overview,
}

/// Where a column is among the overview's few (a column that needs ground truth is left out
/// of a scene without it in any case).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Overview {
    Never,
    Always,
    /// On a scene without ground-truth cameras: the figures that need none, in place of the
    /// errors that do.
    WithoutTruth,
}

const COLUMNS: [Column; 10] = [
    Column {
        figure: Figure::ER,
        title: "E_R",
        help: "Mean over cameras 2…K of the distance between the estimated and true unit quaternions, sign-aligned (the paper's Table 4)",
        digits: 4,
        overview: Overview::Never,
    },
    Column {
        figure: Figure::RotationError,
        title: "rot. err °",
        help: "Mean over cameras 2…K of the angle between the estimated and true rotation, degrees",
        digits: 2,
        overview: Overview::Always,
    },
    Column {
        figure: Figure::WorstRotationMedian,
        title: "worst cam° md",
        help: "Median over estimates of the worst camera's rotation error, in degrees",
        digits: 2,
        overview: Overview::Always,
    },
    Column {
        figure: Figure::TranslationError,
        title: "E_t mm",
        help: "Mean over cameras 2…K of the distance between the estimated and true translation, mm (camera 0's frame, the ground truth's scale)",
        digits: 0,
        overview: Overview::Never,
    },
    Column {
        figure: Figure::E2d,
        title: "E_2D px",
        help: "Reprojection error of the estimated 3D joints through the estimated cameras against the 2D detections, px",
        digits: 1,
        overview: Overview::WithoutTruth,
    },
    Column {
        figure: Figure::Epipolar,
        title: "epipolar px",
        help: "Median distance from each detection to the epipolar lines of the same joint's detections in the other views, under the estimated cameras, px: a check of the cameras that needs neither triangulation nor ground truth",
        digits: 1,
        overview: Overview::WithoutTruth,
    },
    Column {
        figure: Figure::Mpjpe,
        title: "MPJPE mm",
        help: "Mean per-joint position error against the reference 3D joints (real data: triangulation with the ground-truth cameras), mm",
        digits: 1,
        overview: Overview::Always,
    },
    Column {
        figure: Figure::PaMpjpe,
        title: "PA mm",
        help: "MPJPE after a per-frame similarity alignment (Procrustes) to the reference: the skeleton's shape alone, mm",
        digits: 1,
        overview: Overview::Never,
    },
    Column {
        figure: Figure::Seconds,
        title: "time s",
        help: "Wall time per estimate, seconds",
        digits: 3,
        overview: Overview::Never,
    },
    Column {
        figure: Figure::Failures,
        title: "failed",
        help: "Estimates with no answer or a camera more than 10° off",
        digits: 0,
        overview: Overview::Always,
    },
];

/// Which of the metrics a table shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Columns {
    All,
    /// The overview's few, so that the window's and the clip's tables fit side by side (the
    /// Table page has every column).
    Overview,
}

impl Columns {
    /// Whether the column is shown for a report of a scene with (`truth`) or without
    /// ground-truth cameras.
    fn shows(self, column: &Column, truth: bool) -> bool {
        if column.figure.needs_truth() && !truth {
            return false;
        }
        match (self, column.overview) {
            (Self::All, _) | (_, Overview::Always) => true,
            (Self::Overview, Overview::WithoutTruth) => !truth,
            (Self::Overview, Overview::Never) => false,
        }
    }
}

/// The method a report's row names.
pub(super) fn method_of(name: &str) -> Option<Method> {
    Method::ALL.into_iter().find(|m| m.name() == name)
}

/// `v` with `digits` decimals (from 10⁷ on, in scientific notation), "n/a" where it is not finite.
pub(super) fn number_text(v: f64, digits: usize) -> String {
    if v.is_finite() {
        crate::eval::figure_text(v, digits)
    } else {
        "n/a".to_string()
    }
}

/// Whether a cell's figure is hidden: a measured time where timings are hidden.
fn hidden(c: &Column, hide_timings: bool) -> bool {
    c.figure.is_timing() && hide_timings
}

/// A cell as shown (without the best's mark): a dash for a hidden figure.
fn cell_text(c: &Column, m: &MethodReport, hide_timings: bool) -> String {
    if hidden(c, hide_timings) {
        "—".to_string()
    } else {
        number_text(c.figure.of(m), c.digits)
    }
}

/// Per column, the rows of the best (smallest finite) value among methods without ground truth:
/// every row whose figure reads the same as the best's once written with the column's digits,
/// so that a tie on screen is starred on each of its rows.
pub fn best_rows(report: &EvalReport) -> Vec<Vec<usize>> {
    COLUMNS
        .iter()
        .map(|c| {
            let candidates: Vec<(usize, f64)> = report
                .methods
                .iter()
                .enumerate()
                .filter(|(_, m)| !method_of(&m.name).is_some_and(Method::needs_ground_truth))
                .map(|(i, m)| (i, c.figure.of(m)))
                .filter(|(_, v)| v.is_finite())
                .collect();
            let Some(least) = candidates.iter().map(|(_, v)| *v).min_by(f64::total_cmp) else {
                return Vec::new();
            };
            let least_text = number_text(least, c.digits);
            candidates
                .into_iter()
                .filter(|(_, v)| number_text(*v, c.digits) == least_text)
                .map(|(i, _)| i)
                .collect()
        })
        .collect()
}

/// The columns `columns` shows for `report`, each with its best rows ([`best_rows`]).
fn shown_columns<'a>(
    columns: Columns,
    report: &'a EvalReport,
    best: &'a [Vec<usize>],
) -> impl Iterator<Item = (&'static Column, &'a Vec<usize>)> {
    COLUMNS
        .iter()
        .zip(best)
        .filter(move |(c, _)| columns.shows(c, report.ground_truth_cameras))
}

/// `hide_timings` replaces measured times (snapshots must not depend on the clock). Returns
/// the table's width (without its footnote, which wraps).
pub fn table_ui(ui: &mut egui::Ui, id: &str, report: &EvalReport, hide_timings: bool, columns: Columns) -> f32 {
    let best = best_rows(report);
    let shown = || shown_columns(columns, report, &best);
    let gap = if columns == Columns::All { 14.0 } else { 8.0 };
    let grid = egui::Grid::new(id).striped(true).spacing([gap, 4.0]).show(ui, |ui| {
        ui.label(RichText::new("method").strong());
        for (c, _) in shown() {
            ui.label(RichText::new(c.title).strong()).on_hover_text(c.help);
        }
        ui.end_row();
        for (i, m) in report.methods.iter().enumerate() {
            let color = method_of(&m.name).map_or(Color32::WHITE, method_color);
            ui.label(RichText::new(&m.name).color(color));
            for (c, best_row) in shown() {
                let text = cell_text(c, m, hide_timings);
                if best_row.contains(&i) && !hidden(c, hide_timings) {
                    ui.label(
                        RichText::new(format!("{text} *"))
                            .strong()
                            .color(Color32::from_rgb(120, 230, 140)),
                    );
                } else {
                    ui.label(text);
                }
            }
            ui.end_row();
        }
    });
    let key = match (columns, report.ground_truth_cameras) {
        (Columns::All, true) => "worst cam° md: median worst-camera rotation error · PA: MPJPE after a per-frame similarity alignment · * best among methods without ground truth (calibrated and ba-gt use it)",
        (Columns::All, false) => "no ground-truth cameras: the errors against them are left out · * best",
        (Columns::Overview, _) => "* best without ground truth",
    };
    ui.label(RichText::new(format!("{} · {} · {key}", report.dataset, estimates_text(report))).small());
    grid.response.rect.width()
}

/// The table with every column as Markdown, the best of each column in bold as the app stars
/// it, and the footnote's dataset and frames under it: for a paper or an issue.
pub fn table_markdown(report: &EvalReport, hide_timings: bool) -> String {
    let best = best_rows(report);
    let shown = || shown_columns(Columns::All, report, &best);
    let mut out = String::from("| method |");
    for (c, _) in shown() {
        out += &format!(" {} |", c.title);
    }
    out += "\n|---|";
    out += &"---:|".repeat(shown().count());
    out += "\n";
    for (i, m) in report.methods.iter().enumerate() {
        out += &format!("| {} |", m.name);
        for (c, best_row) in shown() {
            let text = cell_text(c, m, hide_timings);
            if best_row.contains(&i) && !hidden(c, hide_timings) {
                out += &format!(" **{text}** |");
            } else {
                out += &format!(" {text} |");
            }
        }
        out += "\n";
    }
    out += &format!(
        "\n{} · {} · **bold**: best among methods without ground truth (calibrated and ba-gt use it)\n",
        report.dataset,
        estimates_text(report)
    );
    out
}

/// A table's title, with a button that copies the table as Markdown ([`table_markdown`]) where
/// `report` is given.
pub fn table_title_ui(ui: &mut egui::Ui, title: &str, report: Option<&EvalReport>, hide_timings: bool) {
    ui.horizontal(|ui| {
        ui.label(RichText::new(title).strong());
        if let Some(report) = report {
            if ui
                .small_button("Copy as Markdown")
                .on_hover_text("Copies the table, every column, for a paper or an issue")
                .clicked()
            {
                ui.ctx().copy_text(table_markdown(report, hide_timings));
            }
        }
    });
}

/// Each method's failed estimates as buttons named by their frames' numbers (of `frames`, the
/// report's scene's: the first and last of a window), why on hover, at most `SHOWN` a method;
/// returns the index of the first frame of the window clicked. `window`: the report's frames
/// per window.
pub fn failed_frames_ui(
    ui: &mut egui::Ui,
    report: &EvalReport,
    frames: &[crate::scene::Frame],
    window: usize,
) -> Option<usize> {
    const SHOWN: usize = 24;
    let failing: Vec<&MethodReport> = report.methods.iter().filter(|m| !m.failed_windows.is_empty()).collect();
    if failing.is_empty() {
        return None;
    }
    let mut clicked = None;
    let what = if window > 1 {
        format!("{window}-frame windows")
    } else {
        "frames".to_string()
    };
    // Without ground-truth cameras no camera can be found off: a failure is no answer.
    let why = if report.ground_truth_cameras {
        format!("no answer or a camera over {FAILURE_DEG}° off")
    } else {
        "no answer".to_string()
    };
    ui.label(RichText::new(format!("Failed {what} ({why}); click one to open it")).small());
    let number = |i: usize| frames.get(i).map_or(i as i64, |f| f.number);
    // A wrapped row per method (in a grid's cell a wrapped row has no width to wrap in).
    for m in failing {
        ui.horizontal_wrapped(|ui| {
            let color = method_of(&m.name).map_or(Color32::WHITE, method_color);
            ui.label(RichText::new(&m.name).small().color(color));
            for failed in m.failed_windows.iter().take(SHOWN) {
                let index = failed.first_frame;
                // A window is named by its frames' range (cut at the clip's end), a frame by its
                // number.
                let last = (index + window.max(1)).min(frames.len()).max(index + 1) - 1;
                let name = if last > index {
                    format!("{}–{}", number(index), number(last))
                } else {
                    number(index).to_string()
                };
                if ui.small_button(name).on_hover_text(&failed.why).clicked() {
                    clicked = Some(index);
                }
            }
            if m.failed_windows.len() > SHOWN {
                ui.label(RichText::new(format!("… {} more", m.failed_windows.len() - SHOWN)).small());
            }
        });
    }
    clicked
}

/// A `pt` run's wall time by stage, or dashes for every figure where timings are hidden.
pub fn stage_times_text(stages: &StageTimes, hide_timings: bool) -> String {
    stages.describe(|seconds| {
        if hide_timings {
            "—".to_string()
        } else {
            format!("{:.1}", 1e3 * seconds)
        }
    })
}

/// One line per run that recorded its stages: where the time of the table's column went.
pub fn stage_times_ui(ui: &mut egui::Ui, runs: &[MethodRun], hide_timings: bool) {
    let timed: Vec<(&MethodRun, &StageTimes)> = runs.iter().filter_map(|r| Some((r, r.stages.as_ref()?))).collect();
    if timed.is_empty() {
        return;
    }
    egui::Grid::new("stage-times").spacing([8.0, 2.0]).show(ui, |ui| {
        for (run, stages) in timed {
            ui.label(RichText::new(run.method.name()).small().color(method_color(run.method)));
            ui.label(RichText::new(format!("time by stage: {}", stage_times_text(stages, hide_timings))).small())
                .on_hover_text(
                    "start: the person search, the eight-point estimate and the bundle adjustment of the \
                     candidates; drawing, likelihood and densities: every iteration's samples, their \
                     likelihoods and their density under every proposal; refit: the weights and the \
                     next proposal; readout: the answer, its joints and volumes, the trace",
                );
            ui.end_row();
        }
    });
}

/// How the report's frames were estimated, in words: "1 frame", "100 frames, one estimate
/// each", "100 frames in windows of 20", "20 frames, one estimate".
fn estimates_text(report: &EvalReport) -> String {
    match (report.frames, report.window.as_str()) {
        (1, _) => "1 frame".to_string(),
        (n, "1") => format!("{n} frames, one estimate each"),
        (n, "all") => format!("{n} frames, one estimate"),
        (n, w) => format!("{n} frames in windows of {w}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_figures_are_written_in_scientific_notation_and_the_rest_in_full() {
        assert_eq!(number_text(236252583323117.8, 1), "2.4e14");
        assert_eq!(number_text(-1.5e9, 0), "-1.5e9");
        assert_eq!(number_text(9_999_999.0, 0), "9999999");
        assert_eq!(number_text(12447.14, 1), "12447.1");
        assert_eq!(number_text(f64::NAN, 2), "n/a");
    }

    fn row(name: &str, rot_err_deg: f64, failures: usize) -> MethodReport {
        MethodReport {
            name: name.to_string(),
            rot_err_deg,
            failures,
            e_2d_px: f64::NAN,
            ..Default::default()
        }
    }

    #[test]
    fn every_row_that_reads_as_the_best_is_starred_and_a_ground_truth_method_never() {
        let report = EvalReport {
            methods: vec![
                row("calibrated", 0.0, 0),
                row("ransac8", 8.65, 1),
                row("ba", 6.901, 0),
                row("ba-gt", 6.0, 0),
                row("pt", 6.904, 0),
                row("pt-points", 6.899, 2),
            ],
            ..Default::default()
        };
        let column = |title: &str| {
            COLUMNS
                .iter()
                .position(|c| c.title == title)
                .expect("a column of the table")
        };
        let best = best_rows(&report);
        // 6.901, 6.904 and 6.899 all read 6.90; ba-gt's 6.0 and calibrated's 0 use the truth.
        assert_eq!(best[column("rot. err °")], vec![2, 4, 5]);
        assert_eq!(best[column("failed")], vec![2, 4]);
        // A column where no row has a figure stars none.
        assert!(best[column("E_2D px")].is_empty());
    }
}
