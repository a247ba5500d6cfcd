//! Convergence plots, the weight histogram, the 2D embedding of an iteration's samples, the
//! likelihood landscape, and a clip's errors estimate by estimate. The series are computed from
//! the trace (the landscape job, the clip's report) by plain functions; the `_ui` functions only
//! plot them.

use std::ops::RangeInclusive;

use egui::Color32;
use egui_plot::{
    AxisHints, Bar, BarChart, GridInput, GridMark, Legend, Line, Plot, PlotPoint, PlotPoints, Points, VLine,
};

use super::model::Landscape;
use super::style::{method_color, viridis};
use crate::analysis::{embed_samples, tsne_samples_until, TsneOptions};
use crate::estimate::probtri::likelihood::LikelihoodKind;
use crate::eval::rms;
use crate::geometry::camera_center;
use crate::trace::Trace;

/// Per-iteration series of a trace.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Convergence {
    pub ess: Vec<[f64; 2]>,
    pub refit_ess: Vec<[f64; 2]>,
    pub best_log_likelihood: Vec<[f64; 2]>,
    /// Weighted mean log-likelihood of the iteration's own samples (finite ones).
    pub mean_log_likelihood: Vec<[f64; 2]>,
    /// Per non-reference camera: rotation and translation-direction error (degrees) of the
    /// posterior mean.
    pub rotation_error: Vec<Vec<[f64; 2]>>,
    pub translation_error: Vec<Vec<[f64; 2]>>,
    /// The same for the best sample so far.
    pub best_rotation_error: Vec<Vec<[f64; 2]>>,
    /// Per non-reference camera: root mean square over the iteration's samples (those with a
    /// finite likelihood) of the rotation angle (degrees) and of the centre's distance
    /// (normalised units) to the posterior mean: how wide the cloud is, with or without a
    /// ground truth.
    pub rotation_spread: Vec<Vec<[f64; 2]>>,
    pub centre_spread: Vec<Vec<[f64; 2]>>,
}

pub fn convergence(trace: &Trace) -> Convergence {
    let mut c = Convergence::default();
    for it in &trace.iterations {
        let x = it.index as f64;
        c.ess.push([x, it.ess]);
        c.refit_ess.push([x, it.refit_ess]);
        c.best_log_likelihood.push([x, it.best_log_likelihood]);
        let finite: Vec<_> = it.samples.iter().filter(|s| s.log_likelihood.is_finite()).collect();
        let total: f64 = finite.iter().map(|s| s.refit_weight).sum();
        let mean = if total > 0.0 {
            finite.iter().map(|s| s.refit_weight * s.log_likelihood).sum::<f64>() / total
        } else {
            finite.iter().map(|s| s.log_likelihood).sum::<f64>() / finite.len().max(1) as f64
        };
        c.mean_log_likelihood.push([x, mean]);
        if let Some(errors) = &it.mean_errors {
            c.rotation_error.resize(errors.len(), Vec::new());
            c.translation_error.resize(errors.len(), Vec::new());
            for (k, e) in errors.iter().enumerate() {
                c.rotation_error[k].push([x, e.rot_err_deg]);
                c.translation_error[k].push([x, e.trans_dir_err_deg]);
            }
        }
        if let Some(errors) = &it.best_errors {
            c.best_rotation_error.resize(errors.len(), Vec::new());
            for (k, e) in errors.iter().enumerate() {
                c.best_rotation_error[k].push([x, e.rot_err_deg]);
            }
        }
        let cameras = it.posterior_mean.len().saturating_sub(1);
        let drawn: Vec<_> = finite.iter().filter(|s| s.poses.len() == cameras + 1).collect();
        if cameras > 0 && !drawn.is_empty() {
            c.rotation_spread.resize(cameras, Vec::new());
            c.centre_spread.resize(cameras, Vec::new());
            for k in 0..cameras {
                let mean = &it.posterior_mean[k + 1];
                let rotation = rms(drawn
                    .iter()
                    .map(|s| s.poses[k + 1].rotation.angle_to(&mean.rotation).to_degrees()));
                let centre = rms(drawn
                    .iter()
                    .map(|s| (camera_center(&s.poses[k + 1]) - camera_center(mean)).norm()));
                c.rotation_spread[k].push([x, rotation]);
                c.centre_spread[k].push([x, centre]);
            }
        }
    }
    c
}

/// Histogram of `log10(w / w_max)` of an iteration's samples: (bin centre, count).
pub fn weight_histogram(trace: &Trace, iteration: usize, bins: usize) -> Vec<(f64, usize)> {
    let Some(it) = trace.iterations.get(iteration) else {
        return Vec::new();
    };
    let max = it.samples.iter().map(|s| s.weight).fold(0.0, f64::max);
    let low = -8.0;
    let width = -low / bins as f64;
    let mut counts = vec![0usize; bins];
    for s in &it.samples {
        if s.weight > 0.0 && max > 0.0 {
            let x = (s.weight / max).log10().max(low);
            counts[(((x - low) / width) as usize).min(bins - 1)] += 1;
        }
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, n)| (low + (i as f64 + 0.5) * width, n))
        .collect()
}

const CAMERA_COLORS: [Color32; 6] = [
    Color32::from_rgb(255, 120, 80),
    Color32::from_rgb(90, 200, 255),
    Color32::from_rgb(150, 230, 90),
    Color32::from_rgb(240, 200, 60),
    Color32::from_rgb(220, 120, 240),
    Color32::from_rgb(160, 160, 160),
];

fn camera_color(k: usize) -> Color32 {
    CAMERA_COLORS[k % CAMERA_COLORS.len()]
}

/// Grid steps of 1, 2 and 5 times a power of ten, the smallest at least the plot's base step,
/// each a multiple of the one before (1, 2, 10 or 2, 10, 20 or 5, 10, 20): egui_plot labels each
/// step's lines where they have room, so a step that is no multiple of the finer one (5 after 2)
/// puts a label between two others (−14, −15, −16); and its default steps by powers of ten
/// labelled a range like −27…−10 (a frame's log-likelihood) with one line.
fn one_two_five_steps(input: GridInput) -> [f64; 3] {
    let base = input.base_step_size.abs().max(1e-300);
    let mut steps = [0.0; 3];
    let mut found = 0;
    let mut power = base.log10().floor() as i32 - 1;
    while found < 3 {
        for m in [1.0, 2.0, 5.0] {
            let step = m * 10f64.powi(power);
            let multiple = found == 0 || {
                let ratio = step / steps[found - 1];
                (ratio - ratio.round()).abs() < 1e-9
            };
            if step >= base && found < 3 && multiple {
                steps[found] = step;
                found += 1;
            }
        }
        power += 1;
    }
    steps
}

/// A tick's label with as many decimals as its step needs (0.05 → two, 2.5 → one), the same for
/// every tick of that step: egui_plot's default rounds −log10(step), so 0.05 steps read "0.1,
/// 0.1" and 0.5 steps "0, 1, 1".
fn tick_label(mark: GridMark, _range: &RangeInclusive<f64>) -> String {
    let decimals = (0..9)
        .find(|&d| {
            let scaled = mark.step_size.abs() * 10f64.powi(d);
            (scaled - scaled.round()).abs() <= 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(9) as usize;
    // A mark at zero computed as −1e-17 would read "-0.00".
    let value = if mark.value.abs() < 1e-9 * mark.step_size.abs() {
        0.0
    } else {
        mark.value
    };
    format!("{value:.decimals$}")
}

/// [`one_two_five_steps`] of at least 1, for an axis of iterations.
fn iteration_steps(input: GridInput) -> [f64; 3] {
    one_two_five_steps(GridInput {
        base_step_size: input.base_step_size.max(1.0),
        ..input
    })
}

/// A convergence plot: iterations along x (0 is the initial proposal's draws).
fn plot(id: &str, height: f32, legend: bool) -> Plot<'static> {
    let plot = Plot::new(id.to_string())
        .height(height)
        .x_axis_label("iteration")
        .allow_scroll(false)
        .x_grid_spacer(egui_plot::uniform_grid_spacer(iteration_steps))
        .y_grid_spacer(egui_plot::uniform_grid_spacer(one_two_five_steps))
        .x_axis_formatter(tick_label)
        .y_axis_formatter(tick_label);
    if legend {
        plot.legend(Legend::default().position(egui_plot::Corner::RightTop))
    } else {
        plot
    }
}

/// ESS, log-likelihood and error of the posterior mean against the iteration (without ground
/// truth: the samples' spread about it), the chosen iteration marked. `compact`: ESS and
/// rotation error (or spread) only.
pub fn convergence_ui(ui: &mut egui::Ui, trace: &Trace, iteration: usize, camera_names: &[String], compact: bool) {
    let c = convergence(trace);
    // Without a ground truth the error plots would be empty: the cloud's spread instead.
    let truth = !c.rotation_error.is_empty();
    let rows = if compact { 1.0 } else { 2.0 };
    let height = ((ui.available_height() - rows * 22.0) / rows - 4.0).clamp(60.0, 320.0);
    // Unnamed, so it stays out of the legend.
    let marker = || VLine::new("", iteration as f64).color(Color32::from_white_alpha(120));
    let name = |k: usize| {
        camera_names
            .get(k + 1)
            .cloned()
            .unwrap_or_else(|| format!("camera {}", k + 1))
    };
    let ess_ui = |ui: &mut egui::Ui| {
        ui.label("effective sample size");
        plot("ess", height, true).show(ui, |p| {
            p.line(Line::new("ESS", PlotPoints::from(c.ess.clone())).color(Color32::LIGHT_BLUE));
            p.line(Line::new("refit ESS", PlotPoints::from(c.refit_ess.clone())).color(Color32::KHAKI));
            p.vline(marker());
        });
    };
    // `dashed`: the best sample's error, drawn dashed beside the mean's, unnamed in the legend.
    let error_ui = |ui: &mut egui::Ui, id: &str, title: &str, series: &[Vec<[f64; 2]>], dashed: &[Vec<[f64; 2]>]| {
        ui.label(title);
        if series.is_empty() {
            ui.label("no curves");
            return;
        }
        plot(id, height, true).show(ui, |p| {
            for (k, s) in series.iter().enumerate() {
                p.line(Line::new(name(k), PlotPoints::from(s.clone())).color(camera_color(k)));
            }
            for (k, s) in dashed.iter().enumerate() {
                p.line(
                    Line::new("", PlotPoints::from(s.clone()))
                        .color(camera_color(k))
                        .style(egui_plot::LineStyle::dashed_loose()),
                );
            }
            p.vline(marker());
        });
    };
    if compact {
        ui.columns(2, |columns| {
            ess_ui(&mut columns[0]);
            if truth {
                error_ui(
                    &mut columns[1],
                    "rot-err",
                    "rotation error (°): posterior mean, best sample dashed",
                    &c.rotation_error,
                    &c.best_rotation_error,
                );
            } else {
                error_ui(&mut columns[1], "rot-spread", ROTATION_SPREAD, &c.rotation_spread, &[]);
            }
        });
        return;
    }
    ui.columns(2, |columns| {
        ess_ui(&mut columns[0]);
        columns[1].label("log-likelihood of the iteration's samples");
        plot("loglik", height, true).show(&mut columns[1], |p| {
            p.line(Line::new("best", PlotPoints::from(c.best_log_likelihood.clone())).color(Color32::GOLD));
            p.line(Line::new("mean", PlotPoints::from(c.mean_log_likelihood.clone())).color(Color32::LIGHT_GREEN));
            p.vline(marker());
        });
    });
    ui.columns(2, |columns| {
        if truth {
            error_ui(
                &mut columns[0],
                "rot-err",
                "rotation error (°): posterior mean, best sample dashed",
                &c.rotation_error,
                &c.best_rotation_error,
            );
            error_ui(
                &mut columns[1],
                "trans-err",
                "translation direction error of the posterior mean (°)",
                &c.translation_error,
                &[],
            );
        } else {
            error_ui(&mut columns[0], "rot-spread", ROTATION_SPREAD, &c.rotation_spread, &[]);
            error_ui(&mut columns[1], "centre-spread", CENTRE_SPREAD, &c.centre_spread, &[]);
        }
    });
}

const ROTATION_SPREAD: &str = "no ground truth: spread of the samples about the posterior mean, rotation (°, RMS)";
const CENTRE_SPREAD: &str = "camera centres' spread about the posterior mean (normalised units, RMS)";

/// How an iteration's samples are laid out in 2D.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum EmbeddingKind {
    /// Weighted PCA: distances and the cloud's contraction are faithful.
    #[default]
    Pca,
    /// t-SNE, as the paper's Figure 4: modes separate, distances are not kept.
    Tsne,
}

/// 2D coordinates of an iteration's samples (same order) and the names of the two axes;
/// empty by default.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Embedding {
    pub coords: Vec<[f64; 2]>,
    pub axes: [String; 2],
}

/// The layout of an iteration's samples about its posterior mean ([`embed_samples`],
/// [`tsne_samples_until`]); empty for an iteration the trace lacks.
pub fn embedding(trace: &Trace, iteration: usize, kind: EmbeddingKind) -> Embedding {
    embedding_until(trace, iteration, kind, &|| false).unwrap_or_default()
}

/// [`embedding`], given up (`None`) when `stop` says so during a t-SNE.
pub fn embedding_until(
    trace: &Trace,
    iteration: usize,
    kind: EmbeddingKind,
    stop: &(dyn Fn() -> bool + Sync),
) -> Option<Embedding> {
    let Some(it) = trace.iterations.get(iteration) else {
        return Some(Embedding::default());
    };
    let samples = it.weighted_poses();
    match kind {
        EmbeddingKind::Pca => {
            let (coords, share) = embed_samples(&samples, &it.posterior_mean);
            Some(Embedding {
                coords,
                axes: [
                    format!("PC1 ({:.0}%)", 100.0 * share[0]),
                    format!("PC2 ({:.0}%)", 100.0 * share[1]),
                ],
            })
        }
        EmbeddingKind::Tsne => Some(Embedding {
            coords: tsne_samples_until(&samples, &it.posterior_mean, &TsneOptions::default(), stop)?,
            axes: ["t-SNE 1".into(), "t-SNE 2".into()],
        }),
    }
}

/// The weight histogram and the embedding (from [`embedding`]) of the chosen iteration's
/// samples, `selected` (a sample of this iteration) ringed; returns a sample clicked in the
/// embedding.
pub fn samples_ui(
    ui: &mut egui::Ui,
    trace: &Trace,
    iteration: usize,
    embedding: Option<&Embedding>,
    selected: Option<usize>,
) -> Option<usize> {
    let mut clicked = None;
    // Room below for the scatter's colour key.
    let height = (ui.available_height() - 30.0).clamp(120.0, 320.0);
    ui.columns(2, |columns| {
        let bars: Vec<Bar> = weight_histogram(trace, iteration, 32)
            .into_iter()
            .map(|(x, n)| Bar::new(x, n as f64).width(0.25))
            .collect();
        Plot::new("weights")
            .height(height)
            .x_axis_label("log10(w / w_max)")
            .y_axis_label("samples")
            .x_grid_spacer(egui_plot::uniform_grid_spacer(one_two_five_steps))
            .y_grid_spacer(egui_plot::uniform_grid_spacer(one_two_five_steps))
            .x_axis_formatter(tick_label)
            .y_axis_formatter(tick_label)
            .allow_scroll(false)
            .show(&mut columns[0], |p| {
                p.bar_chart(BarChart::new("weights", bars).color(Color32::LIGHT_BLUE))
            });
        match embedding {
            Some(embedding) => clicked = embedding_ui(&mut columns[1], trace, iteration, embedding, height, selected),
            None => {
                columns[1].horizontal(|ui| {
                    ui.spinner();
                    ui.label("computing the t-SNE of the samples…");
                });
            }
        }
    });
    clicked
}

/// The scatter; returns the sample whose point was clicked (within 8 points).
fn embedding_ui(
    ui: &mut egui::Ui,
    trace: &Trace,
    iteration: usize,
    embedding: &Embedding,
    height: f32,
    selected: Option<usize>,
) -> Option<usize> {
    let coords = &embedding.coords;
    let it = trace.iterations.get(iteration)?;
    let finite: Vec<f64> = it
        .samples
        .iter()
        .map(|s| s.log_likelihood)
        .filter(|v| v.is_finite())
        .collect();
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    // One series per colour bin: egui_plot colours a series, not a point.
    const BINS: usize = 12;
    let mut binned: Vec<Vec<[f64; 2]>> = vec![Vec::new(); BINS + 1];
    for (s, c) in it.samples.iter().zip(coords.iter()) {
        let bin = if s.log_likelihood.is_finite() && hi > lo {
            (((s.log_likelihood - lo) / (hi - lo)) * (BINS - 1) as f64).round() as usize + 1
        } else if s.log_likelihood.is_finite() {
            BINS
        } else {
            0
        };
        binned[bin].push(*c);
    }
    let shown = Plot::new("embedding")
        .height(height)
        .data_aspect(1.0)
        .x_axis_label(embedding.axes[0].clone())
        .y_axis_label(embedding.axes[1].clone())
        // Both axes on one spacer: egui_plot's powers of ten labelled a PC1 axis of ±0.6
        // with "0" alone.
        .x_grid_spacer(egui_plot::uniform_grid_spacer(one_two_five_steps))
        .y_grid_spacer(egui_plot::uniform_grid_spacer(one_two_five_steps))
        .x_axis_formatter(tick_label)
        .y_axis_formatter(tick_label)
        .allow_scroll(false)
        .show(ui, |p| {
            for (bin, points) in binned.into_iter().enumerate() {
                if points.is_empty() {
                    continue;
                }
                let (name, color) = if bin == 0 {
                    ("masked".to_string(), Color32::DARK_GRAY)
                } else {
                    let t = (bin - 1) as f64 / (BINS - 1) as f64;
                    (format!("log L ~ {:.0}", lo + t * (hi - lo)), viridis(t))
                };
                p.points(Points::new(name, PlotPoints::from(points)).color(color).radius(2.0));
            }
            if let Some(c) = selected.and_then(|s| coords.get(s)) {
                p.points(
                    Points::new("selected", PlotPoints::from(vec![*c]))
                        .color(Color32::WHITE)
                        .radius(6.0)
                        .filled(false),
                );
            }
        });
    let clicked = shown
        .response
        .clicked()
        .then(|| shown.response.interact_pointer_pos())
        .flatten()
        .and_then(|at| {
            coords
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    (
                        i,
                        shown
                            .transform
                            .position_from_point(&PlotPoint::new(c[0], c[1]))
                            .distance(at),
                    )
                })
                .filter(|(_, d)| *d < 8.0)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
        });
    let masked = it.samples.len() - finite.len();
    if finite.is_empty() {
        ui.label(format!("every sample masked ({masked}, grey)"));
        return clicked;
    }
    ui.horizontal(|ui| {
        let (low, high) = log_likelihood_key(lo, hi);
        super::style::color_bar_ui(ui, viridis, &low, &high);
        if masked > 0 {
            ui.label(format!("· {masked} masked (grey)"));
        }
        ui.label(egui::RichText::new("· click a point: that sample").weak());
    });
    clicked
}

/// The ends of the scatter's colour key: the shown iteration's lowest and highest finite
/// log-likelihood.
pub fn log_likelihood_key(lo: f64, hi: f64) -> (String, String) {
    (format!("colour: log L {lo:.1}"), format!("{hi:.1}"))
}

/// One plot per likelihood: log L - max along the sweep through the estimate and through the
/// ground truth.
pub fn landscape_ui(ui: &mut egui::Ui, landscape: &Landscape, estimate_color: Color32) {
    let kinds = landscape
        .through_estimate
        .as_ref()
        .or(landscape.through_truth.as_ref())
        .map_or(0, Vec::len);
    if kinds == 0 {
        ui.label("Nothing to sweep: no estimate and no ground truth.");
        return;
    }
    // The whole page: a steep end (floored at −400) leaves the top little room otherwise.
    let height = (ui.available_height() - 30.0).max(120.0);
    ui.columns(kinds, |columns| {
        for (i, column) in columns.iter_mut().enumerate() {
            let curve = |set: &Option<Vec<crate::analysis::SweepCurve>>| {
                set.as_ref()
                    .map(|c| (c[i].kind, finite_segments(&landscape.angles_deg, &c[i].log_likelihood)))
            };
            let estimate = curve(&landscape.through_estimate);
            let truth = curve(&landscape.through_truth);
            let kind = estimate
                .as_ref()
                .or(truth.as_ref())
                .map(|c| c.0)
                .unwrap_or(LikelihoodKind::Product);
            column.label(egui::RichText::new(super::value_name(&kind)).strong());
            Plot::new(format!("landscape-{i}"))
                .height(height)
                .legend(Legend::default())
                .x_grid_spacer(egui_plot::uniform_grid_spacer(degree_steps))
                // The whole requested sweep, masked ends included (they show as gaps).
                .include_x(landscape.angles_deg.first().copied().unwrap_or(-1.0))
                .include_x(landscape.angles_deg.last().copied().unwrap_or(1.0))
                // Narrow columns: egui_plot's default 60–80 pt spacing would hide all but 0.
                .custom_x_axes(vec![AxisHints::new_x()
                    .label("turn (°)")
                    .label_spacing(28.0..=36.0)
                    .formatter(tick_label)])
                .y_axis_label("log L - max")
                .allow_scroll(false)
                .show(column, |p| {
                    // Same name, one legend entry: a curve broken where its hypotheses are masked.
                    for segment in estimate.into_iter().flat_map(|(_, s)| s) {
                        p.line(Line::new("through the estimate", PlotPoints::from(segment)).color(estimate_color));
                    }
                    for segment in truth.into_iter().flat_map(|(_, s)| s) {
                        p.line(Line::new("through the truth", PlotPoints::from(segment)).color(Color32::LIGHT_GRAY));
                    }
                    p.vline(VLine::new("", 0.0).color(Color32::from_white_alpha(60)));
                });
        }
    });
}

/// The curve's runs of finite values (a masked hypothesis, `-inf`, breaks it), floored at -400
/// so that one steep end does not flatten the rest.
fn finite_segments(angles_deg: &[f64], log_likelihood: &[f64]) -> Vec<Vec<[f64; 2]>> {
    let mut segments: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut open = false;
    for (a, v) in angles_deg.iter().zip(log_likelihood) {
        if v.is_finite() {
            if !open {
                segments.push(Vec::new());
                open = true;
            }
            segments
                .last_mut()
                .expect("a segment was just opened")
                .push([*a, v.max(-400.0)]);
        } else {
            open = false;
        }
    }
    segments
}

/// Grid steps in degrees (15, 45, 90 for a ±180° sweep): about four labelled marks, at
/// multiples a reader of angles expects rather than egui_plot's powers of ten.
fn degree_steps(input: GridInput) -> [f64; 3] {
    const STEPS: [[f64; 3]; 8] = [
        [0.5, 1.0, 2.0],
        [1.0, 2.5, 5.0],
        [1.0, 5.0, 10.0],
        [2.5, 5.0, 15.0],
        [5.0, 15.0, 30.0],
        [5.0, 15.0, 45.0],
        [15.0, 45.0, 90.0],
        [30.0, 90.0, 180.0],
    ];
    let width = (input.bounds.1 - input.bounds.0).abs();
    *STEPS
        .iter()
        .find(|s| width / s[2] <= 4.5)
        .unwrap_or(&STEPS[STEPS.len() - 1])
}

/// Legend of the methods' colours, and under it `hint` (how to use the view) greyed.
pub fn method_legend_ui(ui: &mut egui::Ui, methods: &[crate::estimate::Method], truth: bool, hint: &str) {
    ui.horizontal_wrapped(|ui| {
        if truth {
            ui.label(egui::RichText::new("ground truth").color(super::style::TRUTH));
        }
        for m in methods {
            ui.label(egui::RichText::new(m.name()).color(method_color(*m)));
        }
    });
    // Its own row, wrapped to the column.
    ui.label(egui::RichText::new(hint).weak());
}

/// What the clip's plot draws per estimate: the worst camera's rotation error where the scene
/// has ground-truth cameras, else the median epipolar distance (what a recording without a
/// calibration can still be judged by).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClipMetric {
    WorstRotation,
    Epipolar,
}

impl ClipMetric {
    /// The lowest value drawn: the calibrated oracle's error, and any camera found exactly,
    /// sit on this floor rather than at −∞ on a log axis.
    const FLOOR: f64 = 0.01;

    fn unit(self) -> &'static str {
        match self {
            Self::WorstRotation => "°",
            Self::Epipolar => " px",
        }
    }

    fn axis(self) -> &'static str {
        match self {
            Self::WorstRotation => "worst camera",
            Self::Epipolar => "epipolar distance",
        }
    }

    /// What the plot's heading calls it.
    pub fn heading(self) -> &'static str {
        match self {
            Self::WorstRotation => "Along the clip: each method's worst camera, estimate by estimate",
            Self::Epipolar => "Along the clip: each method's median epipolar distance, estimate by estimate",
        }
    }
}

/// One method's [`ClipMetric`] per estimate of a clip, for [`clip_errors_ui`].
#[derive(Clone, Debug, PartialEq)]
pub struct ClipErrorSeries {
    pub method: crate::estimate::Method,
    /// Per estimate that answered: (index of its first frame, [that frame's number, log10 of
    /// the value]).
    pub points: Vec<(usize, [f64; 2])>,
}

/// The metric the report can give, and its series for the report's methods among `shown`, in
/// the report's order. The calibrated oracle (no error by definition) and methods with nothing
/// to draw are left out.
pub fn clip_error_series(
    report: &crate::eval::EvalReport,
    frames: &[crate::scene::Frame],
    shown: &[crate::estimate::Method],
) -> (ClipMetric, Vec<ClipErrorSeries>) {
    use crate::estimate::Method;
    let metric = if report.ground_truth_cameras {
        ClipMetric::WorstRotation
    } else {
        ClipMetric::Epipolar
    };
    let series = report
        .methods
        .iter()
        .filter_map(|m| {
            let method = super::table::method_of(&m.name)?;
            (method != Method::Calibrated && shown.contains(&method)).then_some((method, m))
        })
        .map(|(method, m)| ClipErrorSeries {
            method,
            points: m
                .windows
                .iter()
                .filter_map(|w| {
                    let value = match metric {
                        ClipMetric::WorstRotation => w.worst_rot_err_deg,
                        ClipMetric::Epipolar => w.epipolar_px_median,
                    }?;
                    let number = frames.get(w.first_frame).map_or(w.first_frame as i64, |f| f.number);
                    Some((w.first_frame, [number as f64, value.max(ClipMetric::FLOOR).log10()]))
                })
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect();
    (metric, series)
}

/// A log axis's tick: the value its mark stands for, in `unit`.
fn log_tick_label(mark: GridMark, unit: &str) -> String {
    let value = 10f64.powf(mark.value);
    if value >= 1.0 {
        format!("{value:.0}{unit}")
    } else {
        format!("{value}{unit}")
    }
}

/// Each method's `metric` along the clip (log scale; for the rotation error the failure line
/// at [`crate::eval::FAILURE_DEG`]); hover a point for its frame and value. Returns the index of
/// the first frame of the estimate clicked.
pub fn clip_errors_ui(
    ui: &mut egui::Ui,
    metric: ClipMetric,
    series: &[ClipErrorSeries],
    window: usize,
) -> Option<usize> {
    if series.is_empty() {
        return None;
    }
    let failure = (metric == ClipMetric::WorstRotation).then_some(crate::eval::FAILURE_DEG);
    let x_label = if window > 1 {
        format!("first frame of each {window}-frame window")
    } else {
        "frame".to_string()
    };
    // The methods' names above the plot: a legend inside it covered the clip's last frames.
    let methods: Vec<crate::estimate::Method> = series.iter().map(|s| s.method).collect();
    method_legend_ui(
        ui,
        &methods,
        false,
        &match failure {
            Some(f) => format!(
                "log scale; dashed: the failure threshold ({f}°); hover a point for its frame and error, click it to open that estimate"
            ),
            None => "log scale; no ground truth: the detections' median distance from the other views' epipolar lines; hover a point for its frame, click it to open that estimate".to_string(),
        },
    );
    let shown = Plot::new("clip-errors")
        .height(220.0)
        .x_axis_label(x_label)
        .y_axis_label(metric.axis())
        .allow_scroll(false)
        .x_grid_spacer(egui_plot::uniform_grid_spacer(iteration_steps))
        .x_axis_formatter(tick_label)
        // A line at every power of ten.
        .y_grid_spacer(egui_plot::uniform_grid_spacer(|_| [1.0, 1.0, 1.0]))
        .y_axis_formatter(move |mark, _| log_tick_label(mark, metric.unit()))
        // 1 to 180 at least (degrees, or pixels); further where a value is.
        .include_y(0.0)
        .include_y(180f64.log10())
        .label_formatter(|hover| match hover {
            egui_plot::HoverPosition::NearDataPoint {
                plot_name, position, ..
            } if !plot_name.is_empty() => Some(format!(
                "{plot_name}\nframe {:.0}: {:.2}{}",
                position.x,
                10f64.powf(position.y),
                metric.unit()
            )),
            _ => None,
        })
        .show(ui, |p| {
            if let Some(failure) = failure {
                p.hline(
                    egui_plot::HLine::new("", failure.log10())
                        .color(Color32::from_white_alpha(150))
                        .style(egui_plot::LineStyle::dashed_loose()),
                );
            }
            for s in series {
                let points: Vec<[f64; 2]> = s.points.iter().map(|(_, p)| *p).collect();
                let color = method_color(s.method);
                p.line(Line::new(s.method.name(), PlotPoints::from(points.clone())).color(color));
                p.points(
                    Points::new(s.method.name(), PlotPoints::from(points))
                        .color(color)
                        .radius(2.0),
                );
            }
        });
    let at = shown
        .response
        .clicked()
        .then(|| shown.response.interact_pointer_pos())
        .flatten()?;
    series
        .iter()
        .flat_map(|s| &s.points)
        .map(|(index, p)| {
            let distance = shown
                .transform
                .position_from_point(&PlotPoint::new(p[0], p[1]))
                .distance(at);
            (*index, distance)
        })
        .filter(|(_, d)| *d < 8.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(index, _)| index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clip_error_series_are_the_reports_rows_of_the_shown_methods() {
        use crate::estimate::Method;
        use crate::eval::{evaluate, EvalOptions, Window};
        use crate::scene::synthetic::{generate, SyntheticOptions};
        let scene = generate(&SyntheticOptions::noisy(6, 4.0, 0.05)).unwrap();
        let methods = vec![Method::Calibrated, Method::Ransac8, Method::Ba, Method::BaGt];
        let report = evaluate(&scene, &EvalOptions::new(methods, Window::Frames(1), 0), &|| {});
        // ba is hidden; the calibrated oracle is never drawn.
        let (metric, series) = clip_error_series(
            &report,
            &scene.frames,
            &[Method::Calibrated, Method::Ransac8, Method::BaGt],
        );
        let drawn: Vec<Method> = series.iter().map(|s| s.method).collect();
        assert_eq!(drawn, [Method::Ransac8, Method::BaGt]);
        for s in &series {
            let m = report.methods.iter().find(|m| m.name == s.method.name()).unwrap();
            let answered: Vec<_> = m.windows.iter().filter(|w| w.worst_rot_err_deg.is_some()).collect();
            assert_eq!(s.points.len(), answered.len(), "{}", m.name);
            for ((index, [x, y]), w) in s.points.iter().zip(answered) {
                assert_eq!(*index, w.first_frame);
                assert_eq!(*x, scene.frames[w.first_frame].number as f64);
                let worst = w.worst_rot_err_deg.unwrap();
                assert_eq!(*y, worst.max(ClipMetric::FLOOR).log10());
            }
        }
        assert_eq!(metric, ClipMetric::WorstRotation);
        // Without ground-truth cameras: each estimate's epipolar distance instead.
        let mut blind = report.clone();
        blind.ground_truth_cameras = false;
        let (metric, series) = clip_error_series(&blind, &scene.frames, &[Method::Ransac8]);
        assert_eq!(metric, ClipMetric::Epipolar);
        let ransac8 = report.methods.iter().find(|m| m.name == "ransac8").unwrap();
        let epipolar: Vec<f64> = ransac8.windows.iter().filter_map(|w| w.epipolar_px_median).collect();
        let drawn: Vec<f64> = series[0].points.iter().map(|(_, p)| p[1]).collect();
        assert_eq!(
            drawn,
            epipolar
                .iter()
                .map(|e| e.max(ClipMetric::FLOOR).log10())
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn grid_steps_are_one_two_five_times_a_power_of_ten_each_a_multiple_of_the_last() {
        let steps = |base: f64| {
            one_two_five_steps(GridInput {
                bounds: (-27.0, -10.0),
                base_step_size: base,
            })
        };
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * y);
        assert!(close(steps(0.3), [0.5, 1.0, 2.0]), "{:?}", steps(0.3));
        assert!(close(steps(1.0), [1.0, 2.0, 10.0]), "{:?}", steps(1.0));
        assert!(close(steps(7.0), [10.0, 20.0, 100.0]), "{:?}", steps(7.0));
        assert!(close(steps(0.0011), [0.002, 0.01, 0.02]), "{:?}", steps(0.0011));
    }

    #[test]
    fn every_tick_label_reads_back_as_its_own_value() {
        let mut steps: Vec<f64> = [0.0011, 0.003, 0.02, 0.04, 0.3, 0.45, 1.0, 2.2, 7.0, 40.0]
            .into_iter()
            .flat_map(|base| {
                one_two_five_steps(GridInput {
                    bounds: (-1.0, 1.0),
                    base_step_size: base,
                })
            })
            .collect();
        steps.extend([2.5, 15.0, 45.0]);
        for step in steps {
            let labels: Vec<String> = (-20..=20)
                .map(|n| {
                    let value = n as f64 * step;
                    let label = tick_label(GridMark { value, step_size: step }, &(-1.0..=1.0));
                    let read: f64 = label.parse().unwrap_or(f64::NAN);
                    assert!(
                        (read - value).abs() <= 1e-6 * step,
                        "step {step}: {value} labelled {label}"
                    );
                    label
                })
                .collect();
            assert!(!labels
                .iter()
                .any(|l| l.starts_with("-0") && l.parse::<f64>() == Ok(0.0)));
        }
        assert_eq!(
            tick_label(
                GridMark {
                    value: 0.1,
                    step_size: 0.05
                },
                &(0.0..=1.0)
            ),
            "0.10"
        );
        assert_eq!(
            tick_label(
                GridMark {
                    value: 30.0,
                    step_size: 15.0
                },
                &(0.0..=1.0)
            ),
            "30"
        );
    }

    #[test]
    fn a_masked_turn_breaks_the_landscape_curve() {
        let angles = [-2.0, -1.0, 0.0, 1.0, 2.0, 3.0];
        let values = [
            -1.0,
            f64::NEG_INFINITY,
            0.0,
            -900.0,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        assert_eq!(
            finite_segments(&angles, &values),
            vec![vec![[-2.0, -1.0]], vec![[0.0, 0.0], [1.0, -400.0]]]
        );
        assert!(finite_segments(&angles, &[f64::NEG_INFINITY; 6]).is_empty());
    }

    #[test]
    fn the_degree_grid_labels_each_sweep_at_a_few_round_angles() {
        // The app's three sweeps, with egui_plot's margin of a few per cent.
        for (half, large) in [(10.0, 5.0), (45.0, 30.0), (180.0, 90.0)] {
            let steps = degree_steps(GridInput {
                bounds: (-1.05 * half, 1.05 * half),
                base_step_size: 0.1,
            });
            assert_eq!(steps[2], large, "±{half}°");
            assert!(steps[0] < steps[1] && steps[1] < steps[2]);
        }
    }
}
