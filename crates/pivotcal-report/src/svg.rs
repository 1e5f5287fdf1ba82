//! What every figure draws with: the page's palette and font, the SVG canvas, axis
//! ticks, and the error a drawing fails with.

use plotters::prelude::*;

/// Width of the SVG figures (px).
pub(crate) const WIDTH: u32 = 960;
/// Columns of the plots over time, within [`WIDTH`].
pub(crate) const PLOT_COLUMNS: usize = 820;

pub(crate) const BLUE: RGBColor = RGBColor(31, 119, 180);
pub(crate) const DARK_BLUE: RGBColor = RGBColor(8, 48, 107);
pub(crate) const RED: RGBColor = RGBColor(214, 39, 40);
pub(crate) const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub(crate) const GREY: RGBColor = RGBColor(140, 140, 140);
pub(crate) const LIGHT: RGBColor = RGBColor(225, 225, 225);
/// One colour per divot, repeating past eight.
pub(crate) const DIVOT_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
];
/// The font of every figure: the reader's own sans-serif, nothing embedded or fetched.
pub(crate) const FONT: &str = "sans-serif";

/// A drawing's result: its error is the drawing library's message.
pub(crate) type Draw<T = ()> = Result<T, String>;

/// The drawing library's error as the message of [`Draw`].
pub(crate) fn fail<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The colour of divot `k`.
pub(crate) fn divot_colour(k: usize) -> RGBColor {
    DIVOT_COLOURS[k % DIVOT_COLOURS.len()]
}

/// Draws into an SVG string of `size` px.
pub(crate) fn svg(size: (u32, u32), draw: impl FnOnce(Area) -> Draw) -> Draw<String> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        draw(root.clone())?;
        root.present().map_err(fail)?;
    }
    Ok(s)
}

/// The figures' font at `size` px.
pub(crate) fn text_style(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// A tick label for an axis spanning `range`: enough decimals to tell ticks apart,
/// scientific notation for tiny ranges.
pub(crate) fn tick(v: f64, range: f64) -> String {
    if v.abs() <= range.abs() * 1e-9 {
        return "0".to_string();
    }
    if range.abs() < 1e-3 {
        return format!("{v:.1e}");
    }
    let decimals = (2.0 - range.abs().log10().floor()).clamp(0.0, 6.0) as usize;
    format!("{v:.decimals$}")
}

/// A chart of the figures: `f64` on both axes, drawn into an SVG string.
pub(crate) type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A drawing area of the figures.
pub(crate) type Area<'b> = DrawingArea<SVGBackend<'b>, plotters::coord::Shift>;

/// The legend box of the figures, in the upper right corner.
pub(crate) fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, font: u32, opacity: f64) -> Draw {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(opacity))
        .border_style(GREY)
        .label_font(text_style(font))
        .draw()
        .map_err(fail)
}

/// How a legend entry shows its series.
#[derive(Clone, Copy)]
pub(crate) enum Mark {
    /// A dot (points).
    Dot,
    /// A filled bar (bands, bars, ticks).
    Bar,
    /// A line.
    Line,
    /// A dashed line (limits).
    Dashed,
}

/// A legend entry drawn above a plot rather than over it ([`keys_height`],
/// [`draw_keys`]): in a plot whose data may fill every corner, a legend inside would
/// hide some.
pub(crate) struct Key {
    pub mark: Mark,
    pub style: ShapeStyle,
    pub text: String,
}

/// Font size of the legend rows, and their height (px).
const KEY_FONT: u32 = 13;
const KEY_ROW: u32 = 19;

/// The legend's entries in rows that fit in `width` px: the indices of each row's.
fn key_rows(keys: &[Key], width: f64) -> Vec<Vec<usize>> {
    let mut rows: Vec<Vec<usize>> = Vec::new();
    let mut used = f64::INFINITY;
    for (k, key) in keys.iter().enumerate() {
        let w = key_width(key);
        if used + w > width {
            rows.push(Vec::new());
            used = 0.0;
        }
        if let Some(row) = rows.last_mut() {
            row.push(k);
        }
        used += w;
    }
    rows
}

/// The room an entry takes (px): its swatch, its text at 0.55 em a character (the
/// widest common sans-serif faces average under 0.5 em over words and spaces; the
/// drawing library writes a font size of `KEY_FONT` / 1.24 px), and the gap to the
/// next.
fn key_width(key: &Key) -> f64 {
    let px = f64::from(KEY_FONT) / 1.24;
    22.0 + 0.55 * px * key.text.chars().count() as f64 + 18.0
}

/// The room (px) for the legend's rows in a figure `width` px wide, from `left`.
fn key_room(width: u32, left: i32) -> f64 {
    f64::from(width) - f64::from(left) - 24.0
}

/// The height (px) of the legend rows of `keys` in a figure `width` px wide, drawn from
/// `left` px.
pub(crate) fn keys_height(keys: &[Key], width: u32, left: i32) -> u32 {
    match key_rows(keys, key_room(width, left)).len() as u32 {
        0 => 0,
        n => n * KEY_ROW + 8,
    }
}

/// Draws the legend rows of `keys` into `area`, left to right from `left` px.
pub(crate) fn draw_keys(area: &Area, keys: &[Key], left: i32) -> Draw {
    let (w, _) = area.dim_in_pixel();
    for (r, row) in key_rows(keys, key_room(w, left)).iter().enumerate() {
        let y = 6 + r as i32 * KEY_ROW as i32 + KEY_ROW as i32 / 2;
        let mut x = left;
        for &k in row {
            let key = &keys[k];
            let s = key.style;
            match key.mark {
                Mark::Dot => area.draw(&Circle::new((x + 8, y), 4, s)),
                Mark::Bar => area.draw(&Rectangle::new([(x, y - 5), (x + 16, y + 5)], s)),
                Mark::Line => area.draw(&PathElement::new(vec![(x, y), (x + 16, y)], s)),
                Mark::Dashed => area
                    .draw(&PathElement::new(vec![(x, y), (x + 6, y)], s))
                    .and_then(|_| area.draw(&PathElement::new(vec![(x + 10, y), (x + 16, y)], s))),
            }
            .map_err(fail)?;
            area.draw(&Text::new(
                key.text.clone(),
                (x + 22, y),
                text_style(KEY_FONT).pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Center,
                )),
            ))
            .map_err(fail)?;
            x += key_width(key).round() as i32;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows keep every entry, in order, and each row fits its room unless it holds
    /// a single entry wider than the room.
    #[test]
    fn legend_rows_fit_their_room() {
        let keys: Vec<Key> = [3usize, 40, 12, 70, 5, 5, 5, 160, 30]
            .iter()
            .map(|&n| Key {
                mark: Mark::Dot,
                style: BLUE.filled(),
                text: "x".repeat(n),
            })
            .collect();
        for room in [300.0, 600.0, 852.0] {
            let rows = key_rows(&keys, room);
            let flat: Vec<usize> = rows.iter().flatten().copied().collect();
            assert_eq!(flat, (0..keys.len()).collect::<Vec<_>>());
            for row in &rows {
                let w: f64 = row.iter().map(|&k| key_width(&keys[k])).sum();
                assert!(w <= room || row.len() == 1, "{room}: {row:?} takes {w}");
            }
        }
        assert!(key_rows(&[], 500.0).is_empty());
        assert_eq!(keys_height(&[], 960, 84), 0);
    }
}
