//! NDI CSV (being written).
use crate::lines::{Row, RowParser, Span};
use crate::{ReadError, ReadOptions};
use std::path::Path;
#[derive(Clone)]
pub(crate) struct NdiLayout;
impl RowParser for NdiLayout {
    fn parse(&mut self, _line: &[u8]) -> Row {
        Row::Error("NDI CSV is not read yet".into())
    }
}
pub(crate) fn open(
    _p: &Path,
    display: &str,
    _o: &ReadOptions,
) -> Result<(NdiLayout, Span, String), ReadError> {
    Err(ReadError {
        file: display.into(),
        line: None,
        message: "NDI CSV is not read yet".into(),
    })
}
