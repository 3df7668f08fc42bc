//! Shared helpers for the workspace tests (analytic formulas and small scenes).
