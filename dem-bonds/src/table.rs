//! Bond types: parameters per pair of particle types, grouped as in the study's
//! Table 2 (groups A-D, 57 types), read from TOML in the format of
//! `shared/data/seed-tables.toml`.

use crate::error::{BondError, non_negative, positive};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Parameters of one bond (EDEM bonding model, physics reference 4.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondParams {
    /// Normal stiffness per unit area S_n [N/m^3].
    pub sn: f64,
    /// Shear stiffness per unit area S_t [N/m^3].
    pub st: f64,
    /// Critical normal (tensile) stress sigma_c [Pa].
    pub sigma_c: f64,
    /// Critical shear stress tau_c [Pa].
    pub tau_c: f64,
    /// Bond radius R_B [m].
    pub radius: f64,
}

impl BondParams {
    /// Cross-section area A = pi R_B^2 [m^2].
    #[inline]
    pub fn area(&self) -> f64 {
        PI * self.radius * self.radius
    }
    /// Polar moment J = pi R_B^4 / 2 [m^4].
    #[inline]
    pub fn polar(&self) -> f64 {
        0.5 * PI * self.radius.powi(4)
    }
    /// Bending moment of area I = J / 2 = pi R_B^4 / 4 [m^4].
    #[inline]
    pub fn inertia(&self) -> f64 {
        0.25 * PI * self.radius.powi(4)
    }
    /// Axial spring k_ax = S_n A [N/m].
    #[inline]
    pub fn k_axial(&self) -> f64 {
        self.sn * self.area()
    }
    /// Shear spring k_sh = S_t A [N/m].
    #[inline]
    pub fn k_shear(&self) -> f64 {
        self.st * self.area()
    }
    /// Twisting spring k_tor = S_t J [N m/rad].
    #[inline]
    pub fn k_twist(&self) -> f64 {
        self.st * self.polar()
    }
    /// Bending spring k_bend = S_n J / 2 = S_n I [N m/rad].
    #[inline]
    pub fn k_bend(&self) -> f64 {
        self.sn * self.inertia()
    }
    /// The loads that break the bond when each acts alone (Potyondy and Cundall 2004:
    /// the largest normal stress -F_n/A + |M_b| R_B/I reaches sigma_c, or the largest
    /// shear stress |F_t|/A + |M_t| R_B/J reaches tau_c).
    ///
    /// ```
    /// // The worked example of physics reference 4.4: R_B = 1 mm, sigma_c = tau_c = 1e7 Pa.
    /// let p = dem_bonds::BondParams { sn: 5e13, st: 5e13 / 2.6, sigma_c: 1e7, tau_c: 1e7, radius: 1e-3 };
    /// let b = p.break_loads();
    /// assert!((b.tension - 31.416).abs() < 1e-3 && (b.shear - 31.416).abs() < 1e-3);
    /// assert!((b.bending - 7.8540e-3).abs() < 1e-7 && (b.torsion - 1.5708e-2).abs() < 1e-6);
    /// ```
    pub fn break_loads(&self) -> BreakLoads {
        BreakLoads {
            tension: self.sigma_c * self.area(),
            shear: self.tau_c * self.area(),
            bending: self.sigma_c * self.inertia() / self.radius,
            torsion: self.tau_c * self.polar() / self.radius,
        }
    }

    /// Checks every value is finite and positive.
    pub fn validate(&self, field: &str) -> Result<(), BondError> {
        positive(&format!("{field}.sn"), self.sn)?;
        positive(&format!("{field}.st"), self.st)?;
        positive(&format!("{field}.sigma_c"), self.sigma_c)?;
        positive(&format!("{field}.tau_c"), self.tau_c)?;
        positive(&format!("{field}.radius"), self.radius)?;
        Ok(())
    }
}

/// The single loads that break a bond ([`BondParams::break_loads`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BreakLoads {
    /// Axial pull sigma_c A [N].
    pub tension: f64,
    /// Shear force tau_c A [N].
    pub shear: f64,
    /// Bending moment sigma_c I / R_B [N m].
    pub bending: f64,
    /// Twisting moment tau_c J / R_B [N m].
    pub torsion: f64,
}

/// One `[[bond]]` entry: a group letter, the pairs of particle types it covers
/// (`"P1-P18"`: each pair is one bond type) and their common parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondEntry {
    /// Group name (the study's A, B, C, D).
    pub group: String,
    /// Pairs of particle type names, `"A-B"`.
    pub pairs: Vec<String>,
    /// Normal stiffness per unit area [N/m^3].
    pub sn: f64,
    /// Shear stiffness per unit area [N/m^3].
    pub st: f64,
    /// Critical normal stress [Pa].
    pub sigma_c: f64,
    /// Critical shear stress [Pa].
    pub tau_c: f64,
    /// Bond radius [m].
    pub radius: f64,
}

impl BondEntry {
    /// The parameters of this entry.
    pub fn params(&self) -> BondParams {
        BondParams { sn: self.sn, st: self.st, sigma_c: self.sigma_c, tau_c: self.tau_c, radius: self.radius }
    }
}

/// `[bond_spread]`: the table's +- spreads, sampled uniformly per bond in
/// [value - spread, value + spread] when asked (EDEM Bonding V2 randomises the
/// stiffness the same way).
///
/// `stiffness` applies to S_n and S_t, `radius` to R_B, `sigma_c_<group>` to the
/// critical normal stress of that group and `tau_c_<group>` to its critical shear
/// stress (when absent, `sigma_c_<group>` is used for tau_c too, as the study's table
/// gives one strength spread per group).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondSpread {
    /// Spread of S_n and S_t [N/m^3].
    #[serde(default)]
    pub stiffness: f64,
    /// Spread of R_B [m].
    #[serde(default)]
    pub radius: f64,
    /// `sigma_c_<group>` and `tau_c_<group>` spreads [Pa].
    #[serde(flatten)]
    pub strength: BTreeMap<String, f64>,
}

impl BondSpread {
    /// Spread of sigma_c for `group`.
    pub fn sigma_c(&self, group: &str) -> f64 {
        self.strength.get(&format!("sigma_c_{group}")).copied().unwrap_or(0.0)
    }
    /// Spread of tau_c for `group` (falls back to the sigma_c spread).
    pub fn tau_c(&self, group: &str) -> f64 {
        self.strength.get(&format!("tau_c_{group}")).copied().unwrap_or_else(|| self.sigma_c(group))
    }
}

/// One bond type: a pair of particle type names with its group and parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondType {
    /// The pair as written in the table, e.g. `P1-P18`.
    pub name: String,
    /// Index of the group in [`BondTable::groups`].
    pub group: u8,
    /// Parameters.
    pub params: BondParams,
}

/// The bond table: `[[bond]]` entries and an optional `[bond_spread]`. Other keys of
/// the file (materials, geometry ...) are ignored, so `seed-tables.toml` reads as is.
///
/// ```
/// let table = dem_bonds::BondTable::from_toml(r#"
///     [[bond]]
///     group = "A"
///     pairs = ["P1-P1", "P2-P2"]
///     sn = 2.15e10
///     st = 1.89e10
///     sigma_c = 1.13e11
///     tau_c = 7.10e10
///     radius = 0.95e-3
/// "#).unwrap();
/// assert_eq!(table.types().len(), 2);
/// assert_eq!(table.groups(), vec!["A".to_string()]);
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BondTable {
    /// The `[[bond]]` entries.
    #[serde(rename = "bond", default)]
    pub entries: Vec<BondEntry>,
    /// The `[bond_spread]` table.
    #[serde(rename = "bond_spread", default, skip_serializing_if = "Option::is_none")]
    pub spread: Option<BondSpread>,
}

impl BondTable {
    /// Parses and validates a table.
    pub fn from_toml(text: &str) -> Result<Self, BondError> {
        let t: BondTable = toml::from_str(text).map_err(|e| BondError::Parse(e.to_string()))?;
        t.validate()?;
        Ok(t)
    }

    /// Reads, parses and validates a table file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, BondError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| BondError::Read { path: path.display().to_string(), message: e.to_string() })?;
        Self::from_toml(&text)
    }

    /// A table of one group `group` with one pair type and the given parameters.
    pub fn single(group: &str, pair: &str, params: BondParams) -> Self {
        BondTable {
            entries: vec![BondEntry {
                group: group.into(),
                pairs: vec![pair.into()],
                sn: params.sn,
                st: params.st,
                sigma_c: params.sigma_c,
                tau_c: params.tau_c,
                radius: params.radius,
            }],
            spread: None,
        }
    }

    /// Checks every value: positive parameters, non-empty groups and pairs, `A-B`
    /// pair syntax, no pair listed twice, spreads below the values they spread.
    pub fn validate(&self) -> Result<(), BondError> {
        let mut seen: BTreeMap<(String, String), String> = BTreeMap::new();
        for (k, e) in self.entries.iter().enumerate() {
            let field = format!("bond[{k}]");
            if e.group.trim().is_empty() {
                return Err(BondError::invalid(format!("{field}.group"), "\"\"", "give a group name such as \"A\""));
            }
            e.params().validate(&field)?;
            if e.pairs.is_empty() {
                return Err(BondError::invalid(
                    format!("{field}.pairs"),
                    "[]",
                    "list at least one pair of particle types, e.g. [\"P1-P1\"]",
                ));
            }
            for (q, p) in e.pairs.iter().enumerate() {
                let (a, b) = split_pair(p).ok_or_else(|| {
                    BondError::invalid(
                        format!("{field}.pairs[{q}]"),
                        format!("{p:?}"),
                        "write a pair as two particle type names joined by '-', e.g. \"P1-P18\"",
                    )
                })?;
                let key = if a <= b { (a.to_string(), b.to_string()) } else { (b.to_string(), a.to_string()) };
                if let Some(prev) = seen.insert(key, format!("{field}.pairs[{q}]")) {
                    return Err(BondError::invalid(
                        format!("{field}.pairs[{q}]"),
                        format!("{p:?}"),
                        format!("this pair of types is already given by {prev}; list each pair once"),
                    ));
                }
            }
        }
        if let Some(s) = &self.spread {
            non_negative("bond_spread.stiffness", s.stiffness)?;
            non_negative("bond_spread.radius", s.radius)?;
            let groups = self.groups();
            for (key, &v) in &s.strength {
                let field = format!("bond_spread.{key}");
                let group = key.strip_prefix("sigma_c_").or_else(|| key.strip_prefix("tau_c_"));
                match group {
                    Some(g) if groups.iter().any(|x| x == g) => {
                        non_negative(&field, v)?;
                    }
                    _ => {
                        return Err(BondError::invalid(
                            field,
                            v,
                            format!(
                                "unknown key: use stiffness, radius, sigma_c_<group> or tau_c_<group> with a group of [{}]",
                                groups.join(", ")
                            ),
                        ));
                    }
                }
            }
            for (k, e) in self.entries.iter().enumerate() {
                let checks = [
                    ("sn", e.sn, s.stiffness, "bond_spread.stiffness".to_string()),
                    ("st", e.st, s.stiffness, "bond_spread.stiffness".to_string()),
                    ("radius", e.radius, s.radius, "bond_spread.radius".to_string()),
                    ("sigma_c", e.sigma_c, s.sigma_c(&e.group), format!("bond_spread.sigma_c_{}", e.group)),
                    ("tau_c", e.tau_c, s.tau_c(&e.group), format!("bond_spread.tau_c_{}", e.group)),
                ];
                for (name, value, spread, sfield) in checks {
                    if spread >= value {
                        return Err(BondError::invalid(
                            sfield,
                            spread,
                            format!("must be below bond[{k}].{name} = {value:e} so that sampled values stay positive"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Group names in order of first appearance.
    pub fn groups(&self) -> Vec<String> {
        let mut g: Vec<String> = Vec::new();
        for e in &self.entries {
            if !g.contains(&e.group) {
                g.push(e.group.clone());
            }
        }
        g
    }

    /// Every bond type (one per pair), in table order.
    pub fn types(&self) -> Vec<BondType> {
        let groups = self.groups();
        let mut out = Vec::new();
        for e in &self.entries {
            let group = groups.iter().position(|g| *g == e.group).expect("group listed") as u8;
            for p in &e.pairs {
                out.push(BondType { name: p.clone(), group, params: e.params() });
            }
        }
        out
    }
}

/// Splits `"A-B"` at its single '-' (type names with '-' are not supported).
pub(crate) fn split_pair(p: &str) -> Option<(&str, &str)> {
    let mut it = p.split('-');
    let (a, b) = (it.next()?.trim(), it.next()?.trim());
    if it.next().is_some() || a.is_empty() || b.is_empty() {
        return None;
    }
    Some((a, b))
}
