//! Named options (`integrator="rk4"`, `prefilter="gentle"`, ...): each one's
//! Python names and core values listed once, for parsing, naming and the
//! constructors' argument extraction. PyO3's own `&str` conversion would raise
//! a bare `TypeError` for `integrator=None`, naming the argument only in a note.

use flapmav_core::control::{Measurement, PrefilterParams, Timing, YLaw};
use flapmav_core::env::ControlMode;
use flapmav_core::{Fidelity, Integrator, StrokeRule, Wing};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::errors::{Kind, error, type_name};

/// The options of the argument `field`: (Python name, core value), the
/// canonical name of each value first.
pub struct Choices<T: 'static> {
    field: &'static str,
    options: &'static [(&'static str, T)],
}

impl<T: Copy> Choices<T> {
    /// "'a', 'b' or 'c'".
    fn listing(&self) -> String {
        let names: Vec<String> = self.options.iter().map(|(n, _)| format!("'{n}'")).collect();
        match names.split_last() {
            Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
            _ => names.concat(),
        }
    }

    fn unknown(&self, shown: &str) -> PyErr {
        error(
            Kind::InvalidConfig,
            format!("`{}` must be {}, got {shown}", self.field, self.listing()),
        )
    }

    /// The value named `name`.
    pub fn parse(&self, name: &str) -> PyResult<T> {
        self.options
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| self.unknown(&format!("{name:?}")))
    }

    /// `obj` as one of the names (a `str`; `DTypeError` otherwise), as the
    /// table's own `'static` name, so a signature can keep a literal default.
    pub fn extract(&self, obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        let s = obj.cast::<PyString>().map_err(|_| {
            error(
                Kind::DType,
                format!(
                    "`{}` must be a str, {}, got {}",
                    self.field,
                    self.listing(),
                    type_name(obj)
                ),
            )
        })?;
        let s = s.to_cow()?;
        self.options
            .iter()
            .find(|(n, _)| *n == s)
            .map(|(n, _)| *n)
            .ok_or_else(|| self.unknown(&format!("{s:?}")))
    }
}

impl<T: Copy + PartialEq> Choices<T> {
    /// The canonical name of `value`.
    pub fn name(&self, value: T) -> &'static str {
        self.options
            .iter()
            .find(|(_, v)| *v == value)
            .map_or("?", |(n, _)| *n)
    }
}

pub const INTEGRATOR: Choices<Integrator> = Choices {
    field: "integrator",
    options: &[
        ("impulse_rk4", Integrator::ImpulseRk4),
        ("rk4", Integrator::Rk4),
        ("frame_split", Integrator::FrameSplit),
    ],
};

pub const STROKE_RULE: Choices<StrokeRule> = Choices {
    field: "stroke_rule",
    options: &[
        ("physical", StrokeRule::Physical),
        ("thesis", StrokeRule::Thesis),
    ],
};

pub const FIDELITY: Choices<Fidelity> = Choices {
    field: "fidelity",
    options: &[
        ("blade_element", Fidelity::BladeElement),
        ("averaged", Fidelity::Averaged),
    ],
};

pub const CONTROL: Choices<ControlMode> = Choices {
    field: "control",
    options: &[
        ("direct", ControlMode::Direct),
        ("residual", ControlMode::Residual),
    ],
};

pub const PREFILTER: Choices<PrefilterParams> = Choices {
    field: "prefilter",
    options: &[
        ("thesis", PrefilterParams::THESIS),
        ("gentle", PrefilterParams::GENTLE),
    ],
};

pub const MEASUREMENT: Choices<Measurement> = Choices {
    field: "measurement",
    options: &[
        ("instantaneous", Measurement::Instantaneous),
        ("beat_mean", Measurement::BeatMean),
        ("lag_compensated", Measurement::LagCompensated),
    ],
};

pub const TIMING: Choices<Timing> = Choices {
    field: "timing",
    options: &[
        ("right_wing", Timing::RightWing),
        ("per_wing", Timing::PerWing),
    ],
};

pub const Y_LAW: Choices<YLaw> = Choices {
    field: "y_law",
    options: &[("printed", YLaw::Printed), ("lqr", YLaw::LqrConsistent)],
};

pub const WING: Choices<Wing> = Choices {
    field: "wing",
    options: &[
        ("right", Wing::Right),
        ("left", Wing::Left),
        ("R", Wing::Right),
        ("L", Wing::Left),
    ],
};

// Extractors for `#[pyo3(from_py_with = ...)]`.

pub fn integrator(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    INTEGRATOR.extract(obj)
}

pub fn stroke_rule(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    STROKE_RULE.extract(obj)
}

pub fn fidelity(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    FIDELITY.extract(obj)
}

pub fn control(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    CONTROL.extract(obj)
}

pub fn prefilter(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    PREFILTER.extract(obj)
}

pub fn measurement(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    MEASUREMENT.extract(obj)
}

pub fn timing(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    TIMING.extract(obj)
}

pub fn y_law(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    Y_LAW.extract(obj)
}

pub fn wing(obj: &Bound<'_, PyAny>) -> PyResult<&'static str> {
    WING.extract(obj)
}
