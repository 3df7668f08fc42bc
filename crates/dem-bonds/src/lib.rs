//! Bonded-particle model (EDEM bonding, after Potyondy and Cundall 2004) with breakage, for dem-core. Filled by its own issue.
#![warn(missing_docs)]
