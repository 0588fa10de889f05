//! The benches' options after cargo's own words (cargo passes `--bench`; anything not asked for
//! is ignored): one reader for every bench.

/// The command line of a bench.
pub struct Options(Vec<String>);

impl Options {
    /// The process's arguments.
    pub fn from_env() -> Self {
        Self(std::env::args().skip(1).collect())
    }

    /// Whether the switch `name` was given.
    pub fn flag(&self, name: &str) -> bool {
        self.0.iter().any(|a| a == name)
    }

    /// The word after `name`, if `name` was given.
    pub fn value(&self, name: &str) -> Option<&str> {
        let at = self.0.iter().position(|a| a == name)?;
        self.0.get(at + 1).map(String::as_str)
    }

    /// The positive integer after `name`, if `name` was given; a panic naming it otherwise.
    pub fn number(&self, name: &str) -> Option<usize> {
        self.0.iter().position(|a| a == name).map(|_| {
            self.value(name)
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| panic!("{name} takes a positive integer"))
        })
    }
}
