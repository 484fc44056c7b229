//! report.html: one self-contained page (inline CSS and SVG, no script, no network), read
//! first: the verdict per track against each threshold, what is physically wrong and when, then
//! the plots behind each figure.

use std::fmt::Write;

use super::RunReport;
use super::svg_plot::{Curve, PALETTE, contact_strip, line_chart};
use crate::pipeline::{TrackRun, ValidateRun};

/// Builds the page of a finished run.
pub fn html_report(run: &ValidateRun, report: &RunReport) -> String {
    let mut h = String::new();
    let stem = run.input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let _ = write!(h, "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>mimic validate: {}</title>\n<style>{CSS}</style></head><body>\n", esc(&stem));
    header(&mut h, run, report);
    for (t, rt) in run.tracks.iter().zip(&report.tracks) {
        track_section(&mut h, t, rt, run, report);
    }
    footer(&mut h, report);
    h.push_str("</body></html>\n");
    h
}

const CSS: &str = "body{font-family:sans-serif;margin:24px;max-width:960px;color:#222}h1{font-size:22px}h2{font-size:18px;margin-top:32px;border-top:1px solid #ccc;padding-top:12px}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ddd;padding:3px 8px;font-size:13px;text-align:left}th{background:#f4f4f4}\
.pass{color:#1a7f37;font-weight:bold}.warn{color:#8a5a00}.fail{color:#c62828;font-weight:bold}.why li{margin:4px 0}figure{margin:12px 0}figcaption{font-size:12px;color:#555}\
pre{font-size:11px;background:#f7f7f7;padding:8px;overflow:auto;max-height:320px}";

fn verdict_span(pass: bool) -> &'static str {
    if pass { "<span class=\"pass\">PASS</span>" } else { "<span class=\"fail\">FAIL</span>" }
}

fn header(h: &mut String, run: &ValidateRun, r: &RunReport) {
    let _ = write!(
        h,
        "<h1>{} {}</h1>\n<p>{} ({:?}), {} frames at {:.2} fps; {} track(s); robot {}.</p>\n",
        verdict_span(r.passed()),
        esc(&run.input.display().to_string()),
        esc(&r.input.sha256[..12.min(r.input.sha256.len())]),
        r.input.kind,
        r.input.frames,
        r.input.fps,
        r.tracks.len(),
        esc(&r.engines.robot)
    );
    h.push_str("<table><tr><th>track</th><th>input frames</th><th>verdict</th><th>failed checks</th></tr>\n");
    for t in &r.tracks {
        let failed: Vec<String> = t.verdict.failed.iter().map(|f| esc(&f.metric)).collect();
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#track-{id}\">{id}</a></td><td>{}–{}</td><td>{}</td><td>{}</td></tr>",
            t.first_frame,
            t.first_frame + t.frames.saturating_sub(1),
            verdict_span(t.verdict.pass),
            if failed.is_empty() { "none".into() } else { failed.join(", ") },
            id = t.id
        );
    }
    h.push_str("</table>\n");
    if let Some(g) = &r.ground {
        let _ = writeln!(
            h,
            "<p>Ground: camera {:.2} m above it, looking {:.1}° down, roll {:.1}° ({} foot points, inlier RMS {:.0} mm).</p>",
            g.camera_height_m,
            g.camera_pitch_down_rad.to_degrees(),
            g.camera_roll_rad.to_degrees(),
            g.points,
            1000.0 * g.inlier_rms_m
        );
        for t in &r.tracks {
            if let Some(p) = t.placement.as_ref().filter(|p| p.mean_lean_deg > LEAN_WARNING_DEG) {
                let _ = writeln!(
                    h,
                    "<p class=\"warn\">Track {} stands {:.1}° off the ground's normal on average (people stand over their feet: beyond {LEAN_WARNING_DEG}°, unless the person leans that far, as a sprinter does, the ground's tilt or the pose estimate's lean toward or away from the camera is off). The camera height and pitch above are then unreliable, and the robot leans with the person.</p>",
                    t.id, p.mean_lean_deg
                );
            }
        }
    }
}

/// A person's mean lean from the ground's normal beyond which the report says the ground or the
/// pose's depth lean is off (degrees): a walk leans 2–5° forward on average, a sprint ~10°.
const LEAN_WARNING_DEG: f64 = 10.0;

/// "frames 3–7, 12 (0.10–0.23 s, 0.40 s)": runs of consecutive frames with their times.
fn frame_runs(frames: &[usize], fps: f64, offset: usize) -> String {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &f in frames {
        match runs.last_mut() {
            Some((_, b)) if *b + 1 == f => *b = f,
            _ => runs.push((f, f)),
        }
    }
    let shown = runs.iter().take(8);
    let text: Vec<String> = shown
        .map(|&(a, b)| {
            let (fa, fb) = (a + offset, b + offset);
            if a == b { format!("frame {fa} ({:.2} s)", a as f64 / fps) } else { format!("frames {fa}–{fb} ({:.2}–{:.2} s)", a as f64 / fps, b as f64 / fps) }
        })
        .collect();
    let more = if runs.len() > 8 { format!(" and {} more runs", runs.len() - 8) } else { String::new() };
    text.join(", ") + &more
}

/// What a failed check means physically.
fn meaning(metric: &str) -> &'static str {
    match metric {
        "pelvis_acceleration_g.max" => "the pelvis accelerates harder than a person can move it: a jump or teleport in the motion",
        "link_acceleration_g.max" => "a link accelerates implausibly hard: the motion jumps between frames",
        "assist_force_fraction_of_weight.max" => "the physics rollout needed a large external push to follow the motion here: the robot cannot do this on its own",
        "assist_force_fraction_of_weight.mean" => "over the clip the rollout leaned on external help: the motion is not balanced",
        "foot_sliding_mm_per_frame.p95" => "planted feet slide along the ground",
        "penetration_mm.max" => "the robot sinks into the ground",
        "|stance_ground_gap_mm.median|" => "the standing foot floats above or sinks below the ground",
        "joint_limit_violations.count" => "joints go beyond their limits",
        "self_collision_frames" => "the robot's links pass through each other",
        _ => "the figure is over its limit",
    }
}

fn track_section(h: &mut String, t: &TrackRun, rt: &super::RunTrack, run: &ValidateRun, r: &RunReport) {
    let s = &t.report.series;
    let fps = s.fps;
    let _ = writeln!(h, "<h2 id=\"track-{}\">Track {}: {} ({} frames, input frames {}–{})</h2>", t.id, t.id, verdict_span(rt.verdict.pass), rt.frames, rt.first_frame, rt.first_frame + rt.frames.saturating_sub(1));
    // ---- what is wrong, and when
    if rt.verdict.failed.is_empty() {
        h.push_str("<p>Every check holds.</p>\n");
    } else {
        h.push_str("<ul class=\"why\">\n");
        for f in &rt.verdict.failed {
            let when = if f.frames.is_empty() { "over the clip".to_string() } else { format!("in {}", frame_runs(&f.frames, fps, t.first_frame)) };
            let _ = writeln!(h, "<li><b>{}</b> = {:.3} (limit {:.3}) {}: {}.</li>", esc(&f.metric), f.value, f.limit, when, meaning(&f.metric));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("<table><tr><th>check</th><th>value</th><th>limit</th><th></th></tr>\n");
    for c in &rt.checks {
        let _ = writeln!(h, "<tr><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td></tr>", esc(&c.metric), c.value, c.limit, verdict_span(c.pass));
    }
    h.push_str("</table>\n");
    let m = &rt.metrics;
    let fi = &rt.fidelity;
    let _ = writeln!(
        h,
        "<p>Tracking (assisted rollout) mean {:.1} mm, max {:.1} mm; free rollout {:.2} s{}; MuJoCo and rapier agree on {:.1} % of foot-frames. Against the human: root {:.0} mm off the scaled pelvis (median, max {:.0}), heading {:.0}° off (median, max {:.0}), {} root jumps, pelvis acceleration max {:.1} g (human {:.1} g), jerk ratio {:.2} (a link-by-link copy of the human would read {:.2}).</p>",
        m.tracking_error_mm.mean,
        m.tracking_error_mm.max,
        m.free_rollout_s,
        if m.free_rollout_fell { " until a fall" } else { ", no fall" },
        100.0 * m.rapier_contact_agreement,
        fi.root_deviation_median_mm,
        fi.root_deviation_max_mm,
        fi.root_heading_deviation_median_deg,
        fi.root_heading_deviation_max_deg,
        fi.root_jumps.frames.len(),
        fi.pelvis_acceleration.robot_max_g,
        fi.pelvis_acceleration.human_max_g,
        fi.jerk_ratio,
        fi.jerk_ratio_link_mix
    );
    // ---- plots
    let feet: Vec<&String> = s.foot_height_m.keys().collect();
    let curves = |map: &std::collections::BTreeMap<String, Vec<f64>>, scale: f64| -> Vec<(String, Vec<f64>)> { map.iter().map(|(k, v)| (k.clone(), v.iter().map(|x| x * scale).collect())).collect() };
    let heights = curves(&s.foot_height_m, 1000.0);
    figure(h, "foot_height", "Lowest sole point of each foot above the ground.", &line_chart("Foot height", "mm", fps, &as_curves(&heights), None));
    let contact: Vec<(String, Vec<f64>)> = match &t.contact_probability {
        Some(p) => (0..2).map(|i| (format!("{} (world stage)", if i == 0 { "left" } else { "right" }), p.iter().map(|c| c[i]).collect())).collect(),
        None => (0..2).map(|i| (format!("{} (detected from the mocap)", if i == 0 { "left" } else { "right" }), t.retarget.human_contact[i].iter().map(|c| if *c { 1.0 } else { 0.0 }).collect())).collect(),
    };
    figure(h, "contact_probability", "The human's contact per foot, as retargeting planted it.", &line_chart("Contact probability", "p", fps, &as_curves(&contact), None));
    let sliding = curves(&s.sliding_mm, 1.0);
    figure(h, "sliding", "Sliding of the lowest sole point on frames in contact (gaps: foot in the air).", &line_chart("Foot sliding in contact", "mm/frame", fps, &as_curves(&sliding), Some(r.thresholds.sliding_threshold_mm)));
    let pen = vec![("deepest contact".to_string(), s.penetration_mm.clone())];
    figure(h, "penetration", "Deepest robot–ground penetration per frame (MuJoCo replay).", &line_chart("Ground penetration", "mm", fps, &as_curves(&pen), Some(r.thresholds.max_penetration_mm)));
    figure(h, "joint_limit_margin", "Distance to the nearest joint limit: the smallest over all joints, and the four joints that come closest.", &line_chart("Joint-limit margin", "rad", fps, &as_curves(&margin_curves(&s.joint_margin_rad)), Some(0.0)));
    joint_margin_table(h, &s.joint_margin_rad, fps, t.first_frame);
    let acc = vec![("pelvis".to_string(), s.pelvis_acceleration_g.clone())];
    figure(h, "pelvis_acceleration", "Pelvis acceleration from second differences of its origin.", &line_chart("Pelvis acceleration", "g", fps, &as_curves(&acc), Some(r.thresholds.max_pelvis_acceleration_g)));
    let assist = vec![("assist force".to_string(), s.assist_force_fraction.clone())];
    figure(h, "assist_force", "External force the assisted rollout needed to follow the motion, as a fraction of the robot's weight.", &line_chart("Assist force", "× m·g", fps, &as_curves(&assist), Some(r.thresholds.max_assist_peak_fraction)));
    let track = vec![("assisted rollout".to_string(), s.tracking_error_mm.clone())];
    figure(h, "tracking_error", "Mean body-position error of the PD-tracked robot against the motion.", &line_chart("Tracking error", "mm", fps, &as_curves(&track), None));
    let mut rows = Vec::new();
    for f in &feet {
        rows.push((format!("{f} MuJoCo"), s.mujoco_contact.get(*f).cloned().unwrap_or_default()));
        rows.push((format!("{f} rapier"), s.rapier_contact.get(*f).cloned().unwrap_or_default()));
    }
    figure(h, "contact_strip", "Foot contact within the tolerance in each engine; red marks where they disagree.", &contact_strip("MuJoCo vs rapier contact", fps, &rows));
    let files: Vec<String> = rt.files.values().map(|f| format!("<code>{}</code>", esc(f))).collect();
    let _ = writeln!(h, "<p>Files: {}.</p>", files.join(", "));
    let _ = run;
}

/// Per joint: its smallest margin to a limit over the clip, and where (collapsed; 29 rows).
fn joint_margin_table(h: &mut String, margins: &[(String, Vec<f64>)], fps: f64, offset: usize) {
    h.push_str("<details><summary>Joint-limit margin per joint</summary><table><tr><th>joint</th><th>smallest margin (rad)</th><th>at input frame</th></tr>\n");
    for (name, m) in margins {
        let (f, v) = m.iter().enumerate().fold((0, f64::INFINITY), |a, (f, v)| if *v < a.1 { (f, *v) } else { a });
        let _ = writeln!(h, "<tr><td>{}</td><td>{v:.3}</td><td>{} ({:.2} s)</td></tr>", esc(name), f + offset, f as f64 / fps);
    }
    h.push_str("</table></details>\n");
}

/// The per-frame minimum over joints, then the four joints with the smallest margin.
fn margin_curves(margins: &[(String, Vec<f64>)]) -> Vec<(String, Vec<f64>)> {
    let n = margins.first().map(|m| m.1.len()).unwrap_or(0);
    let min: Vec<f64> = (0..n).map(|f| margins.iter().map(|m| m.1[f]).fold(f64::INFINITY, f64::min)).collect();
    let mut by_min: Vec<&(String, Vec<f64>)> = margins.iter().collect();
    by_min.sort_by(|a, b| a.1.iter().copied().fold(f64::INFINITY, f64::min).total_cmp(&b.1.iter().copied().fold(f64::INFINITY, f64::min)));
    let mut out = vec![("all joints (min)".to_string(), min)];
    out.extend(by_min.into_iter().take(4).map(|(k, v)| (k.trim_end_matches("_joint").to_string(), v.clone())));
    out
}

fn as_curves(v: &[(String, Vec<f64>)]) -> Vec<Curve<'_>> {
    v.iter().enumerate().map(|(i, (l, vals))| Curve { label: l.clone(), values: vals, color: PALETTE[i % PALETTE.len()] }).collect()
}

fn figure(h: &mut String, id: &str, caption: &str, svg: &str) {
    let _ = writeln!(h, "<figure data-plot=\"{id}\">{svg}<figcaption>{}</figcaption></figure>", esc(caption));
}

fn footer(h: &mut String, r: &RunReport) {
    h.push_str("<h2>Run</h2>\n<table><tr><th>stage</th><th>wall time (s)</th></tr>\n");
    for s in &r.stages_s {
        let _ = writeln!(h, "<tr><td>{}</td><td>{:.2}</td></tr>", esc(&s.stage), s.seconds);
    }
    h.push_str("</table>\n<table><tr><th>component</th><th>version</th></tr>\n");
    for (k, v) in &r.versions {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(k), esc(v));
    }
    h.push_str("</table>\n<details><summary>Config used</summary><pre>");
    h.push_str(&esc(&toml::to_string_pretty(&r.config).unwrap_or_default()));
    h.push_str("</pre></details>\n");
}

/// HTML-escapes text.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_runs_join_consecutive_frames_and_give_their_times() {
        assert_eq!(frame_runs(&[3, 4, 5, 9], 10.0, 0), "frames 3–5 (0.30–0.50 s), frame 9 (0.90 s)");
        assert_eq!(frame_runs(&[0], 30.0, 100), "frame 100 (0.00 s)");
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(esc("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }
}
