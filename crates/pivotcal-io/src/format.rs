//! The handle of a recording format ([`Format`]) and what a caller can ask of one
//! ([`FormatInfo`]): its names, its description and which options apply. It names
//! nothing else of the crate, so that the errors, the options and every reader can
//! carry a format. How a format reads is [`crate::reader`]; the registry of every
//! format is [`crate::formats`].

use std::fmt;

/// A recording format: one entry of the registry ([`Format::ALL`]).
#[derive(Clone, Copy)]
pub struct Format(pub(crate) &'static dyn FormatInfo);

impl Format {
    /// The handle of a format, for the reader's own errors.
    pub(crate) const fn of(format: &'static dyn FormatInfo) -> Format {
        Format(format)
    }

    /// The `--format` name (`table`, `plus`, ...).
    pub fn name(self) -> &'static str {
        self.0.name()
    }

    /// Other names accepted for it (`csv`, `mha`, ...).
    pub fn aliases(self) -> &'static [&'static str] {
        self.0.aliases()
    }

    /// One line for people: what files the format reads.
    pub fn description(self) -> &'static str {
        self.0.description()
    }

    /// Whether it reads a directory rather than a file.
    pub(crate) fn reads_directory(self) -> bool {
        self.0.reads_directory()
    }

    /// Whether a reference tool can be read from the same frames.
    pub(crate) fn reads_reference(self) -> bool {
        self.0.reads_reference()
    }
}

impl PartialEq for Format {
    fn eq(&self, other: &Format) -> bool {
        self.name() == other.name()
    }
}

impl Eq for Format {}

impl std::hash::Hash for Format {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.name().hash(state);
    }
}

impl fmt::Debug for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Format({})", self.name())
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a format is, for the callers: its names, its words for people, and which of the
/// reading options apply to it. The reading itself is [`crate::reader::PoseFormat`].
pub(crate) trait FormatInfo: Sync {
    /// The `--format` name.
    fn name(&self) -> &'static str;

    /// Other names accepted for it.
    fn aliases(&self) -> &'static [&'static str] {
        &[]
    }

    /// One line for people.
    fn description(&self) -> &'static str;

    /// Whether it reads a directory rather than a file.
    fn reads_directory(&self) -> bool {
        false
    }

    /// Whether a reference tool can be read from the same frames
    /// ([`crate::ReadOptions::reference`]).
    fn reads_reference(&self) -> bool {
        false
    }

    /// Whether [`crate::ReadOptions::columns`] can name its columns.
    fn takes_column_names(&self) -> bool {
        false
    }

    /// Whether [`crate::ReadOptions::variable`] can pick one of its variables.
    fn reads_variables(&self) -> bool {
        false
    }
}
