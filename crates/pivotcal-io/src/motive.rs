//! Motive CSV (being written).
use crate::table::Opened;
use crate::{ReadError, ReadOptions};
use std::path::Path;
pub(crate) fn open(
    _p: &Path,
    display: &str,
    _o: &ReadOptions,
) -> Result<(Opened, Option<String>), ReadError> {
    Err(ReadError {
        file: display.into(),
        line: None,
        message: "Motive CSV is not read yet".into(),
    })
}
