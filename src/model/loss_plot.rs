//! A PNG plot of a training loss log (`loss.csv` of [`super::train`]): loss per step (light)
//! and its 50-step running mean (dark), log-scaled loss axis.

use std::path::Path;

use crate::io::DataError;
use crate::plot::font::draw_text;
use crate::plot::{Rect, RgbImage, write_png};

/// Read `step,loss,…` rows (header skipped, unparsable rows ignored).
pub fn read_loss_csv(path: &Path) -> Result<Vec<(usize, f64)>, DataError> {
    let text = crate::io::fsutil::read_text(path)?;
    Ok(text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut it = l.split(',');
            let step = it.next()?.parse().ok()?;
            let loss: f64 = it.next()?.parse().ok()?;
            (loss.is_finite() && loss > 0.0).then_some((step, loss))
        })
        .collect())
}

/// The trailing running mean over `window` points.
pub fn running_mean(values: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let mut sum = 0.0;
    values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            sum += v;
            if i >= w {
                sum -= values[i - w];
            }
            sum / (i + 1).min(w) as f64
        })
        .collect()
}

/// Render the loss curve of `csv` to `png` (800 × 400).
pub fn write_loss_plot(csv: &Path, png: &Path) -> Result<(), DataError> {
    write_loss_plot_titled(csv, png, "training loss (log scale)")
}

/// [`write_loss_plot`] with another title.
pub fn write_loss_plot_titled(csv: &Path, png: &Path, title: &str) -> Result<(), DataError> {
    let rows = read_loss_csv(csv)?;
    let (w, h) = (800u32, 400u32);
    let mut img = RgbImage::new(w, h, [255, 255, 255]);
    let plot = Rect::new(70, 30, w as i64 - 90, h as i64 - 70);
    img.stroke_rect(plot, [0, 0, 0]);
    let full = img.bounds();
    draw_text(&mut img, 70, 8, title, 2, [0, 0, 0], full);
    if rows.len() >= 2 {
        let losses: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let smooth = running_mean(&losses, 50);
        let (lo, hi) = losses
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        let (llo, lhi) = (lo.log10(), hi.log10().max(lo.log10() + 1e-6));
        let s_max = rows[rows.len() - 1].0.max(1) as f64;
        let s_min = rows[0].0 as f64;
        let xy = |step: usize, loss: f64| -> [f32; 2] {
            let u = (step as f64 - s_min) / (s_max - s_min).max(1.0);
            let v = (loss.log10() - llo) / (lhi - llo);
            [
                (plot.x0 as f64 + u * (plot.x1 - plot.x0) as f64) as f32,
                (plot.y1 as f64 - v * (plot.y1 - plot.y0) as f64) as f32,
            ]
        };
        for (series, color, alpha) in [
            (&losses, [150, 180, 230], 0.7f32),
            (&smooth, [20, 40, 140], 1.0f32),
        ] {
            for i in 1..rows.len() {
                img.line(
                    xy(rows[i - 1].0, series[i - 1]),
                    xy(rows[i].0, series[i]),
                    if alpha < 1.0 { 0.6 } else { 1.2 },
                    color,
                    alpha,
                    plot,
                );
            }
        }
        let label = |v: f64| format!("{v:.3}");
        draw_text(&mut img, 4, plot.y0 - 4, &label(hi), 1, [0, 0, 0], full);
        draw_text(&mut img, 4, plot.y1 - 8, &label(lo), 1, [0, 0, 0], full);
        draw_text(
            &mut img,
            plot.x0,
            plot.y1 + 8,
            &format!("step {}", rows[0].0),
            1,
            [0, 0, 0],
            full,
        );
        let end = format!("step {}", rows[rows.len() - 1].0);
        draw_text(
            &mut img,
            plot.x1 - 60,
            plot.y1 + 8,
            &end,
            1,
            [0, 0, 0],
            full,
        );
        let last = format!(
            "last: {:.4} (50-step mean {:.4})",
            losses[losses.len() - 1],
            smooth[smooth.len() - 1]
        );
        draw_text(
            &mut img,
            plot.x0,
            plot.y1 + 30,
            &last,
            2,
            [20, 40, 140],
            full,
        );
    }
    write_png(png, &img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_mean_and_csv_parsing() {
        assert_eq!(
            running_mean(&[1.0, 3.0, 5.0, 7.0], 2),
            vec![1.0, 2.0, 4.0, 6.0]
        );
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("loss.csv");
        std::fs::write(
            &csv,
            "step,loss,lr,seconds\n1,2.0,1e-4,0.5\n2,nan,1e-4,1\n3,1.0,1e-4,2\n",
        )
        .unwrap();
        assert_eq!(read_loss_csv(&csv).unwrap(), vec![(1, 2.0), (3, 1.0)]);
        let png = dir.path().join("loss.png");
        write_loss_plot(&csv, &png).unwrap();
        assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    }
}
