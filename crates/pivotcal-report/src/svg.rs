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
