//! The plots against friction: `slip_vs_friction.png` (the median S and interquartile range per
//! mode) and `completion_vs_friction.png` (the share of runs finished per mode).

use super::*;

/// Per mode and friction, the median S and interquartile range of the finished runs.
pub(super) fn slip_vs_friction(
    dir: &Path,
    rows: &[RunRow],
    modes: &[String],
) -> Result<Option<PathBuf>> {
    let path = dir.join("slip_vs_friction.png");
    let mut slips: BTreeMap<(usize, u64), Vec<f64>> = BTreeMap::new();
    for r in rows {
        if r.outcome == stats::FINISHED && r.total_slip_m.is_finite() && r.friction.is_finite() {
            let m = modes.iter().position(|m| *m == r.mode).unwrap_or(0);
            slips
                .entry((m, r.friction.to_bits()))
                .or_default()
                .push(r.total_slip_m);
        }
    }
    if slips.is_empty() {
        tracing::warn!("{} is not drawn: no run finished", path.display());
        return Ok(None);
    }
    // (mode index, friction, median and quartiles), by mode then friction.
    let mut marks: Vec<(usize, f64, Interval)> = slips
        .into_iter()
        .map(|((m, mu), mut v)| {
            v.sort_by(f64::total_cmp);
            let iv = Interval {
                median: quantile(&v, 0.5),
                lo: quantile(&v, 0.25),
                hi: quantile(&v, 0.75),
            };
            (m, f64::from_bits(mu), iv)
        })
        .collect();
    marks.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let axis = FrictionAxis::new(marks.iter().map(|m| (m.0, m.1)));
    let (frictions, drawn_modes, (x0, x1)) = (&axis.frictions, &axis.modes, axis.range);
    let offset = |m: usize| axis.offset(m);
    let (y0, y1) = log_range(marks.iter().flat_map(|m| [m.2.lo, m.2.median, m.2.hi]), 1.3);
    let floor = |v: f64| if v > y0 { v } else { y0 };
    let drawn = render(&path, |root| {
        let (plot, legend) = layout(
            root,
            "Total slip S against friction: median and interquartile range of the finished runs",
        )?;
        let x_axis = Ticked::linear(x0..x1, frictions.clone());
        let mut chart = chart_builder(&plot, 60).build_cartesian_2d(x_axis, Ticked::log(y0, y1))?;
        draw_mesh(
            &mut chart,
            "ground friction coefficient µ",
            "total slip S (m, log scale)",
            None,
        )?;
        let mut entries = Vec::new();
        for &m in drawn_modes {
            let mode = &modes[m];
            let of_m: Vec<(f64, Interval)> = marks
                .iter()
                .filter(|k| k.0 == m)
                .map(|k| (k.1 + offset(m), k.2))
                .collect();
            let style = line_style(modes, mode);
            let filled = colour(modes, mode).filled();
            chart.draw_series(of_m.iter().map(|(x, iv)| {
                ErrorBar::new_vertical(*x, floor(iv.lo), floor(iv.median), floor(iv.hi), style, 8)
            }))?;
            chart.draw_series(
                of_m.iter()
                    .map(|(x, iv)| Circle::new((*x, floor(iv.median)), 4, filled)),
            )?;
            chart.draw_series(LineSeries::new(
                of_m.iter().map(|(x, iv)| (*x, floor(iv.median))),
                style,
            ))?;
            entries.push((mode.clone(), Mark::Line(style)));
        }
        entries.push(("dots: median over terrains".to_owned(), Mark::Note));
        entries.push(("and replicates; bars: the".to_owned(), Mark::Note));
        entries.push(("quartiles; modes set apart".to_owned(), Mark::Note));
        entries.push(("around each friction".to_owned(), Mark::Note));
        side_legend(&legend, "mode", &entries)
    })?;
    Ok(Some(drawn))
}

/// `completion_vs_friction.png`: per mode and friction, the share of its runs that finished
/// (every terrain of that friction), so a mode that stalls or falls off shows where.
pub(super) fn completion_vs_friction(
    dir: &Path,
    rows: &[RunRow],
    modes: &[String],
) -> Result<Option<PathBuf>> {
    let path = dir.join("completion_vs_friction.png");
    // (mode index, friction) → (finished, runs).
    let mut counts: BTreeMap<(usize, u64), (usize, usize)> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.friction.is_finite()) {
        let m = modes.iter().position(|m| *m == r.mode).unwrap_or(0);
        let c = counts.entry((m, r.friction.to_bits())).or_default();
        c.0 += usize::from(r.outcome == stats::FINISHED);
        c.1 += 1;
    }
    if counts.is_empty() {
        tracing::warn!("{} is not drawn: no runs", path.display());
        return Ok(None);
    }
    let axis = FrictionAxis::new(counts.keys().map(|k| (k.0, f64::from_bits(k.1))));
    let (frictions, drawn_modes, (x0, x1)) = (&axis.frictions, &axis.modes, axis.range);
    let offset = |m: usize| axis.offset(m);
    let drawn = render(&path, |root| {
        let (plot, legend) = layout(root, "Runs finished against friction, per mode")?;
        let x_axis = Ticked::linear(x0..x1, frictions.clone());
        let y_axis = Ticked::linear(-0.02..1.05, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        let mut chart = chart_builder(&plot, 60).build_cartesian_2d(x_axis, y_axis)?;
        draw_mesh(
            &mut chart,
            "ground friction coefficient µ",
            "share of runs finished",
            None,
        )?;
        let mut entries = Vec::new();
        for &m in drawn_modes {
            let mode = &modes[m];
            let points: Vec<(f64, f64)> = counts
                .iter()
                .filter(|(k, _)| k.0 == m)
                .map(|(k, (done, runs))| {
                    (f64::from_bits(k.1) + offset(m), *done as f64 / *runs as f64)
                })
                .collect();
            let style = line_style(modes, mode);
            let filled = colour(modes, mode).filled();
            chart.draw_series(points.iter().map(|p| Circle::new(*p, 4, filled)))?;
            chart.draw_series(LineSeries::new(points.iter().copied(), style))?;
            entries.push((mode.clone(), Mark::Line(style)));
        }
        entries.push(("share over every terrain".to_owned(), Mark::Note));
        entries.push(("of that friction; modes set".to_owned(), Mark::Note));
        entries.push(("apart around each friction".to_owned(), Mark::Note));
        side_legend(&legend, "mode", &entries)
    })?;
    Ok(Some(drawn))
}

/// The friction axis of a plot with one mark per mode and friction: the frictions there are,
/// the modes drawn (in order), the x range, and each mode's offset so that the modes stand apart
/// around each friction.
struct FrictionAxis {
    frictions: Vec<f64>,
    modes: Vec<usize>,
    range: (f64, f64),
    spread: f64,
}

impl FrictionAxis {
    /// From the (mode index, friction) of every mark, ordered by mode.
    fn new(marks: impl Iterator<Item = (usize, f64)> + Clone) -> Self {
        let mut frictions: Vec<f64> = marks.clone().map(|m| m.1).collect();
        frictions.sort_by(f64::total_cmp);
        frictions.dedup();
        let gap = frictions
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let gap = if gap.is_finite() { gap } else { 0.2 };
        let mut modes: Vec<usize> = marks.map(|m| m.0).collect();
        modes.dedup();
        let range = padded(frictions[0], frictions[frictions.len() - 1], 0.1, 0.5 * gap);
        Self {
            frictions,
            modes,
            range,
            spread: 0.25 * gap,
        }
    }

    /// Where mode `m`'s marks stand from their friction.
    fn offset(&self, m: usize) -> f64 {
        let k = self.modes.iter().position(|d| *d == m).unwrap_or(0);
        (k as f64 + 0.5) / self.modes.len() as f64 * self.spread - self.spread / 2.0
    }
}
