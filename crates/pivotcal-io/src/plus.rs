//! PLUS metafile (being written).
use crate::{PoseRecord, ReadError, ReadOptions};
use std::path::Path;
#[derive(Clone)]
pub(crate) struct PlusPlan;
impl PlusPlan {
    pub(crate) fn description(&self) -> String {
        String::new()
    }
    pub(crate) fn records(
        &self,
        _p: &Path,
        display: &str,
    ) -> Result<std::iter::Empty<Result<PoseRecord, ReadError>>, ReadError> {
        Err(ReadError {
            file: display.into(),
            line: None,
            message: "PLUS is not read yet".into(),
        })
    }
}
pub(crate) fn open(_p: &Path, display: &str, _o: &ReadOptions) -> Result<PlusPlan, ReadError> {
    Err(ReadError {
        file: display.into(),
        line: None,
        message: "PLUS is not read yet".into(),
    })
}
