//! The packaged behaviours, by the names a scenario or `--behaviour` gives them.

pub mod beacon;
pub mod explorer;
pub mod supporter;
pub mod tender;

use crate::behaviour::Behaviour;

pub use beacon::Beacon;
pub use explorer::Explorer;
pub use supporter::Supporter;
pub use tender::Tender;

/// Behaviour names and the kinds they are the default for (as the Python SDK's
/// `DEFAULT_BEHAVIOURS`): `node` kinds run the Beacon, `auv` kinds the Tender.
pub const NAMES: &[(&str, &str)] = &[
    ("explorer", "explorer"),
    ("supporter", "supporter"),
    ("beacon", "beacon"),
    ("node", "beacon"),
    ("tender", "tender"),
    ("auv", "tender"),
];

/// The behaviour called `name` (or the default one of kind `name`), ready for `setup`.
pub fn by_name(name: &str) -> Result<Box<dyn Behaviour>, String> {
    let resolved = NAMES.iter().find(|(n, _)| *n == name).map(|(_, b)| *b);
    match resolved {
        Some("explorer") => Ok(Box::<Explorer>::default()),
        Some("supporter") => Ok(Box::<Supporter>::default()),
        Some("beacon") => Ok(Box::<Beacon>::default()),
        Some("tender") => Ok(Box::<Tender>::default()),
        _ => {
            let known: Vec<&str> = NAMES.iter().map(|(n, _)| *n).collect();
            Err(format!("no packaged Rust behaviour {name:?} (those are: {})", known.join(", ")))
        }
    }
}
