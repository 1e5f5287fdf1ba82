//! The x axis of the plots over time.

use pivotcal_engine::ReportData;

/// The x axis of the plots over time: seconds from the first record when every record
/// carries a time (the columns placed at their records' times), else the input index.
pub(crate) struct TimeAxis<'a> {
    total: usize,
    columns: usize,
    /// The first record's time and each column's first and last time.
    times: Option<(f64, &'a [(f64, f64)])>,
    /// Whether the recording has a time column at all.
    has_time: bool,
    data: &'a ReportData,
}

impl<'a> TimeAxis<'a> {
    /// The axis of `columns` columns over the records of `data`.
    pub(crate) fn new(data: &'a ReportData, columns: usize) -> Self {
        let times = match (&data.column_times, data.time_span) {
            (Some(t), Some((start, end))) if t.len() == columns && end > start => {
                Some((start, t.as_slice()))
            }
            _ => None,
        };
        TimeAxis {
            total: data.total.max(1),
            columns: columns.max(1),
            times,
            has_time: data.time_span.is_some(),
            data,
        }
    }

    /// Whether the axis is time.
    pub(crate) fn is_time(&self) -> bool {
        self.times.is_some()
    }

    /// The end of the axis.
    pub(crate) fn end(&self) -> f64 {
        match self.times {
            Some((start, t)) => {
                let last = t.last().map_or(start, |c| c.1) - start;
                // Half a record's interval past the last one, as the index axis has.
                last + 0.5 * last / (self.total.max(2) - 1) as f64
            }
            None => self.total as f64,
        }
    }

    /// The middle of column `c` and its half-width (at least half a column's share).
    pub(crate) fn column(&self, c: usize) -> (f64, f64) {
        let share = 0.5 * self.end() / self.columns as f64;
        match self.times {
            Some((start, t)) => {
                let (a, b) = t[c.min(t.len() - 1)];
                (0.5 * (a + b) - start, (0.5 * (b - a)).max(share))
            }
            None => (
                (c as f64 + 0.5) * self.total as f64 / self.columns as f64,
                share,
            ),
        }
    }

    /// Where the record of input index `index` lies (an index past the last is the
    /// axis's end).
    pub(crate) fn index(&self, index: usize) -> f64 {
        match self.times {
            Some((start, _)) if index < self.total => {
                self.data.time_of(index).map_or(0.0, |t| t - start)
            }
            Some(_) => self.end(),
            None => index as f64,
        }
    }

    /// The axis label, saying which it is.
    pub(crate) fn desc(&self) -> String {
        match (self.times, self.has_time) {
            (Some(_), _) => "time from the first record (s)".to_string(),
            (None, true) => {
                "pose (input index: the recording's times do not increase throughout)".to_string()
            }
            (None, false) => "pose (input index: the recording has no time column)".to_string(),
        }
    }

    /// A tick label.
    pub(crate) fn tick(&self, v: f64) -> String {
        if self.is_time() {
            crate::svg::tick(v, self.end())
        } else {
            format!("{v:.0}")
        }
    }
}
