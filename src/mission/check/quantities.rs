//! Numbers in the mission: a quantity has a unit of the right dimension and
//! a finite SI value; a count is a whole number in range, without a unit.

use super::{Checker, MAX_COUNT};
use crate::mission::ast;
use crate::units::{Dimension, Unit};

impl Checker<'_> {
    /// The SI value of a quantity of the given dimension, or a diagnostic.
    pub(super) fn quantity(
        &mut self,
        q: &ast::Quantity,
        want: Dimension,
        what: &str,
    ) -> Option<f64> {
        let Some(unit_text) = &q.unit else {
            self.error(
                q.span,
                format!("`{}` needs a unit: {what} is {want}", q.number),
                format!("write it with {}", want.examples()),
            );
            return None;
        };
        let unit = Unit::parse(&unit_text.value)?;
        if unit.dimension != want {
            self.error(
                q.span,
                format!(
                    "`{} {}` is {}, but {what} is {want}",
                    q.number, unit_text.value, unit.dimension
                ),
                format!("use {}", want.examples()),
            );
            return None;
        }
        let v = q.value * unit.to_si;
        if !v.is_finite() {
            self.error(q.span, "this number is too large", "");
            return None;
        }
        Some(v)
    }

    pub(super) fn positive(
        &mut self,
        q: &ast::Quantity,
        want: Dimension,
        what: &str,
    ) -> Option<f64> {
        let v = self.quantity(q, want, what)?;
        if v <= 0.0 {
            self.error(q.span, format!("{what} must be above zero"), "");
            return None;
        }
        Some(v)
    }

    pub(super) fn count(&mut self, c: &ast::Count, what: &str) -> Option<u32> {
        if let Some(u) = &c.unit {
            self.error(
                u.span,
                format!("{what} is a plain count, not a quantity in `{}`", u.value),
                format!("write e.g. `{} times`", c.number),
            );
            return None;
        }
        if c.value.fract() != 0.0 || c.value < 1.0 || c.value > MAX_COUNT {
            self.error(
                c.span,
                format!("{what} must be a whole number from 1 to {MAX_COUNT}"),
                "",
            );
            return None;
        }
        Some(c.value as u32)
    }
}
