//! `qcar` for Python: load a `.qcar` model and analyse it into numpy arrays.
//!
//! A thin layer over the `qcar` library, as the CLI is: `qcar::load` reads and compiles
//! the model (case and overrides, imports, the same messages), `qcar::render` renders the
//! diagnostics exactly as the CLI prints them (without colour), and the analyses are the
//! library's. Arrays are handed to numpy as bytes (`numpy.frombuffer`), so the module
//! needs no numpy headers to build; sparse matrices are built by `scipy.sparse`.
//!
//! Units at the surface: frequencies in Hz (`freqs_hz`, `frequency_hz`), poles and zeros
//! in rad/s (complex `s`), everything else SI.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyList, PyTuple};
use qcar::analysis::{self, ChannelRoots, EigenError, Extremum, ExtremumKind};
use qcar::c64;
use qcar::load::{LoadError, Project, Setting};
use qcar::model::{CoordKind, InputKind, Model};
use qcar::render::{DiagnosticFormat, Sources, render_all};

create_exception!(
    qcar,
    QcarError,
    PyException,
    "A model that does not load (its message is the rendered diagnostic, file:line:col, the \
     source line and the hint, as the `qcar` command prints it), a bad argument, or a \
     numerical failure."
);

/// The flag name an override's messages show (`set ks=3kg: ...`).
const SET: &str = "set";
/// The name a study's value's messages show (`study ks=... (value 3kg): ...`).
const STUDY: &str = "study";
/// The name a search's value's messages show (`tune mis (value 1e-1 kg): ...`).
const TUNE: &str = "tune";

fn error(message: impl Into<String>) -> PyErr {
    QcarError::new_err(message.into())
}

/// A load failure as a `QcarError`: a usage line, or the rendered diagnostics.
fn load_error(e: LoadError) -> PyErr {
    match e {
        LoadError::Usage(line) => error(format!("error: {line}")),
        LoadError::Invalid {
            sources,
            diagnostics,
        } => error(
            render_all(&sources, &diagnostics, DiagnosticFormat::Rich, false)
                .trim_end()
                .to_string(),
        ),
    }
}

fn eigen_error(e: EigenError) -> PyErr {
    error(e.to_string())
}

/// A value of `set` or of a study: a string is an expression of the language (`"30 kN/m"`),
/// a number is written as the shortest decimal that reads back exactly (a bare number: for
/// a dimensioned param it is refused, as on the command line).
fn value_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = value.extract::<String>() {
        return Ok(s);
    }
    if let Ok(i) = value.extract::<i64>() {
        return Ok(i.to_string());
    }
    if let Ok(x) = value.extract::<f64>() {
        if !x.is_finite() {
            return Err(error(format!("{x} is not a finite value")));
        }
        // `{:e}` is the shortest representation that reads back bit-exactly.
        return Ok(format!("{x:e}"));
    }
    Err(error(format!(
        "a value is a string (an expression such as \"30 kN/m\") or a number, not {}",
        value.get_type().name()?
    )))
}

/// `set={"ks": "30 kN/m", "beta": 4}` as overrides.
fn settings(set: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<Setting>> {
    let mut out = Vec::new();
    if let Some(set) = set {
        for (name, value) in set.iter() {
            let name: String = name
                .extract()
                .map_err(|_| error("the keys of `set` are param names (strings)"))?;
            let arg = format!("{name}={}", value_text(&value)?);
            out.push(Setting::parse(SET, &arg).map_err(|e| error(format!("error: {}", e.0)))?);
        }
    }
    Ok(out)
}

fn open(path: &str, case: Option<&str>, set: Option<&Bound<'_, PyDict>>) -> PyResult<Project> {
    Project::open(path, case, &settings(set)?).map_err(load_error)
}

/// A numpy array of `values` (complex128) shaped `shape`.
fn complex_array<'py>(
    py: Python<'py>,
    values: &[c64],
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let mut bytes = Vec::with_capacity(16 * values.len());
    for v in values {
        bytes.extend_from_slice(&v.re.to_ne_bytes());
        bytes.extend_from_slice(&v.im.to_ne_bytes());
    }
    array(py, &bytes, "complex128", shape)
}

/// A numpy array of `values` (float64) shaped `shape`.
fn real_array<'py>(
    py: Python<'py>,
    values: &[f64],
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
    array(py, &bytes, "float64", shape)
}

/// A numpy array of `values` (int64) shaped `shape`.
fn index_array<'py>(py: Python<'py>, values: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let bytes: Vec<u8> = values
        .iter()
        .flat_map(|&v| (v as i64).to_ne_bytes())
        .collect();
    array(py, &bytes, "int64", &[values.len()])
}

fn array<'py>(
    py: Python<'py>,
    bytes: &[u8],
    dtype: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let numpy = py.import("numpy")?;
    // A bytearray, so the array is writable and owns a copy.
    let buffer = PyByteArray::new(py, bytes);
    let flat = numpy.call_method1("frombuffer", (buffer, dtype))?;
    flat.call_method1("reshape", (PyTuple::new(py, shape)?,))
}

/// Frequencies (Hz) from Python: a sequence or a numpy array; `None` is the model's sweep.
fn frequencies(model: &Model, freqs_hz: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<f64>> {
    let Some(f) = freqs_hz else {
        return Ok(model.sweep.frequencies_hz());
    };
    let list: Vec<f64> = match f.extract::<Vec<f64>>() {
        Ok(v) => v,
        Err(_) => f
            .call_method0("tolist")
            .and_then(|l| l.extract::<Vec<f64>>())
            .or_else(|_| f.extract::<f64>().map(|x| vec![x]))
            .map_err(|_| error("freqs_hz is a sequence of frequencies in Hz"))?,
    };
    if let Some(bad) = list.iter().find(|f| !f.is_finite() || **f < 0.0) {
        return Err(error(format!(
            "freqs_hz: {bad} is not a frequency (finite, in Hz, >= 0)"
        )));
    }
    Ok(list)
}

/// An extremum as a dict.
fn extremum<'py>(py: Python<'py>, e: &Extremum) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("frequency_hz", e.frequency_hz)?;
    d.set_item("magnitude", e.magnitude)?;
    d.set_item("db", e.db())?;
    d.set_item("singular", e.singular)?;
    Ok(d)
}

fn extrema_lists<'py>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    extrema: &[Extremum],
) -> PyResult<()> {
    for (key, kind) in [
        ("peaks", ExtremumKind::Peak),
        ("notches", ExtremumKind::Notch),
    ] {
        let list = PyList::empty(py);
        for e in extrema.iter().filter(|e| e.kind == kind) {
            list.append(extremum(py, e)?)?;
        }
        d.set_item(key, list)?;
    }
    Ok(())
}

/// The one output or input when `name` is not given, else the named one.
fn pick(model: &Model, output: Option<&str>, input: Option<&str>) -> PyResult<(usize, usize)> {
    let output = match output {
        Some(o) => o.to_string(),
        None => match model.outputs.as_slice() {
            [only] => only.name.clone(),
            [] => return Err(error("the model has no outputs")),
            _ => {
                let names: Vec<&str> = model.outputs.iter().map(|o| o.name.as_str()).collect();
                return Err(error(format!(
                    "the model has several outputs; name one ({})",
                    qcar::syntax::name_list(&names)
                )));
            }
        },
    };
    analysis::channel(model, &output, input).map_err(eigen_error)
}

/// The poles and this channel's zeros, from one reduction of the pencil, as the CLI's
/// `sweep` computes them; zeros of an identically zero channel are none.
type Roots = (Result<Vec<c64>, EigenError>, Result<Vec<c64>, EigenError>);

fn roots(model: &Model, o: usize, i: usize) -> Roots {
    if model.n_free == 0 {
        return (
            analysis::poles(model).map(|p| p.iter().map(|p| p.lambda).collect()),
            zero_list(analysis::zeros(model, o, i)),
        );
    }
    match analysis::EigenSystem::new(model) {
        Ok(mut system) => (
            system
                .pole_report()
                .map(|r| r.poles.iter().map(|p| p.lambda).collect()),
            zero_list(system.zero_report(o, i).map(|r| r.zeros)),
        ),
        Err(e) => (Err(e.clone()), Err(e)),
    }
}

fn zero_list(z: Result<Vec<analysis::Zero>, EigenError>) -> Result<Vec<c64>, EigenError> {
    match z {
        Ok(z) => Ok(z.iter().map(|z| z.s).collect()),
        Err(EigenError::IdenticallyZero) => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// The refined peaks and notches of channel `(o, i)` over `grid`, seeded with `roots`.
fn extrema(
    model: &Model,
    o: usize,
    i: usize,
    grid: &[f64],
    roots: &Roots,
) -> PyResult<Vec<Extremum>> {
    let mut seeds = ChannelRoots::default();
    if model.n_free <= analysis::SEED_LIMIT {
        if let Ok(p) = &roots.0 {
            seeds.poles = Some(p.clone());
        }
        if let Ok(z) = &roots.1 {
            seeds.zeros = Some(z.clone());
        }
    }
    let mut channel =
        analysis::ChannelResponse::new(model, o, i).map_err(|e| error(e.to_string()))?;
    Ok(analysis::extrema_with_roots(grid, &seeds, |f| {
        channel.magnitude(f)
    }))
}

/// A compiled model: its names, and the analyses (frequencies in Hz, roots in rad/s).
#[pyclass(name = "Model", module = "qcar", frozen)]
struct PyModel {
    project: Project,
    model: Model,
    sources: Sources,
}

impl PyModel {
    fn channel(&self, output: Option<&str>, input: Option<&str>) -> PyResult<(usize, usize)> {
        pick(&self.model, output, input)
    }
}

#[pymethods]
impl PyModel {
    /// The model's name (its `model` statement, or the file's stem).
    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    /// The case it was compiled under, or None.
    #[getter]
    fn case(&self) -> Option<String> {
        self.model.case.clone()
    }

    /// The outputs' names, in the order of the FRF's second axis.
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.model.outputs.iter().map(|o| o.name.clone()).collect()
    }

    /// The independent inputs' names, in the order of the FRF's third axis.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.model.inputs.iter().map(|i| i.name.clone()).collect()
    }

    /// Every coordinate's name, free ones first (the order of `matrices()`).
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        self.model.coords.iter().map(|c| c.name.clone()).collect()
    }

    /// The number of free coordinates (the first `n_free` of `coordinates`).
    #[getter]
    fn n_free(&self) -> usize {
        self.model.n_free
    }

    /// The params' values, SI (a dict name -> float).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for p in &self.model.params {
            d.set_item(&p.name, p.value)?;
        }
        Ok(d)
    }

    /// The model's sweep (Hz) as a numpy array.
    #[getter]
    fn sweep_hz<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let f = self.model.sweep.frequencies_hz();
        real_array(py, &f, &[f.len()])
    }

    /// The compiler's warnings, each rendered as the CLI prints it.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.model
            .warnings
            .iter()
            .map(|w| {
                render_all(
                    &self.sources,
                    std::slice::from_ref(w),
                    DiagnosticFormat::Rich,
                    false,
                )
            })
            .collect()
    }

    fn __repr__(&self) -> String {
        let label = self.project.label(&self.model);
        format!(
            "<qcar.Model {label}: {} free coordinates, outputs {:?}, inputs {:?}>",
            self.model.n_free,
            self.outputs(),
            self.inputs()
        )
    }

    /// frf(freqs_hz=None) -> complex numpy array shaped (frequency, output, input).
    ///
    /// The frequency response at `freqs_hz` (Hz; default the model's sweep), the same
    /// engine as `qcar frf`. Where the dynamic stiffness is singular the values are NaN
    /// and a warning names the frequencies.
    #[pyo3(signature = (freqs_hz = None))]
    fn frf<'py>(
        &self,
        py: Python<'py>,
        freqs_hz: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let f = frequencies(&self.model, freqs_hz)?;
        let model = &self.model;
        let frf = py
            .detach(|| qcar::frequency_response(model, &f))
            .map_err(|e| error(e.to_string()))?;
        let (no, ni) = (model.outputs.len(), model.inputs.len());
        let mut values = vec![c64::new(0.0, 0.0); f.len() * no * ni];
        // `responses` are output-major; the array is (frequency, output, input).
        for (k, r) in frf.responses.iter().enumerate() {
            for (j, v) in r.values.iter().enumerate() {
                values[j * no * ni + k] = *v;
            }
        }
        if !frf.singular_hz.is_empty() {
            let warnings = py.import("warnings")?;
            warnings.call_method1(
                "warn",
                (format!(
                    "the dynamic stiffness is singular at {:?} Hz (an undamped resonance on \
                     the grid, or a floating coordinate at 0 Hz); the responses there are NaN",
                    frf.singular_hz
                ),),
            )?;
        }
        if !frf.inaccurate.is_empty() {
            let warnings = py.import("warnings")?;
            let at: Vec<f64> = frf.inaccurate.iter().map(|i| i.frequency_hz).collect();
            warnings.call_method1(
                "warn",
                (format!(
                    "the responses at {at:?} Hz may be less accurate than qcar's target \
                     (the problem is too ill-conditioned there for double precision)"
                ),),
            )?;
        }
        complex_array(py, &values, &[f.len(), no, ni])
    }

    /// poles() -> complex numpy array of the poles in rad/s (one of each pair, Im >= 0,
    /// sorted by modulus), as `qcar poles` gives them.
    fn poles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let model = &self.model;
        let p = py.detach(|| analysis::poles(model)).map_err(eigen_error)?;
        let s: Vec<c64> = p.iter().map(|p| p.lambda).collect();
        complex_array(py, &s, &[s.len()])
    }

    /// zeros(output=None, input=None) -> complex numpy array of the channel's zeros in
    /// rad/s (one of each pair, Im >= 0), as `qcar zeros` gives them. `output` and `input`
    /// may be left out when the model has only one.
    #[pyo3(signature = (output = None, input = None))]
    fn zeros<'py>(
        &self,
        py: Python<'py>,
        output: Option<&str>,
        input: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (o, i) = self.channel(output, input)?;
        let model = &self.model;
        let z = py
            .detach(|| analysis::zeros(model, o, i))
            .map_err(eigen_error)?;
        let s: Vec<c64> = z.iter().map(|z| z.s).collect();
        complex_array(py, &s, &[s.len()])
    }

    /// modes() -> dict of the undamped modes of (Re K, M), as `qcar modes` gives them:
    /// `frequency_hz` (n,), `shape` (n_free, n; column k is mode k over the free
    /// coordinates, unit modal mass), `modal_mass` (n; the shape scaled to a largest
    /// component of 1), `participation` (n, inputs). Damping ratios are the poles'
    /// (`poles()`), not the undamped modes'.
    fn modes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let model = &self.model;
        let modes = py.detach(|| analysis::modes(model)).map_err(eigen_error)?;
        let n = modes.len();
        let nf = model.n_free;
        let ni = model.inputs.len();
        let f: Vec<f64> = modes.iter().map(|m| m.frequency_hz).collect();
        let mut shape = vec![0.0; nf * n];
        for (k, m) in modes.iter().enumerate() {
            for (c, v) in m.shape.iter().enumerate().take(nf) {
                shape[c * n + k] = *v;
            }
        }
        let mass: Vec<f64> = modes.iter().map(|m| m.modal_mass).collect();
        let participation: Vec<f64> = modes
            .iter()
            .flat_map(|m| m.participation.iter().copied())
            .collect();
        let d = PyDict::new(py);
        d.set_item("frequency_hz", real_array(py, &f, &[n])?)?;
        d.set_item("shape", real_array(py, &shape, &[nf, n])?)?;
        d.set_item("coordinates", &self.coordinates()[..nf])?;
        d.set_item("modal_mass", real_array(py, &mass, &[n])?)?;
        d.set_item("participation", real_array(py, &participation, &[n, ni])?)?;
        Ok(d)
    }

    /// matrices() -> dict with `M`, `C` (scipy.sparse.csc_matrix, float64), `K`
    /// (csc_matrix, complex128: Re K + i loss), over every coordinate (free first, then
    /// prescribed: `coordinates`, `n_free`), and `B` (numpy, coordinates x inputs: a unit
    /// column on a displacement input's coordinate, the force direction of a force
    /// input), as `qcar matrices` writes them.
    fn matrices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let model = &self.model;
        let n = model.n_coords();
        let sparse = py.import("scipy.sparse")?;
        let csc = |pattern: qcar::faer::sparse::SymbolicSparseColMatRef<'_, usize>,
                   data: Bound<'py, PyAny>|
         -> PyResult<Bound<'py, PyAny>> {
            let indptr = index_array(py, pattern.col_ptr())?;
            let indices = index_array(py, pattern.row_idx())?;
            let shape = PyTuple::new(py, [n, n])?;
            let args = PyTuple::new(py, [data, indices, indptr])?;
            let kwargs = PyDict::new(py);
            kwargs.set_item("shape", shape)?;
            sparse.call_method("csc_matrix", (args,), Some(&kwargs))
        };
        let m = &model.matrices;
        let d = PyDict::new(py);
        for (key, mat) in [("M", &m.mass), ("C", &m.damping)] {
            let vals = mat.val();
            d.set_item(
                key,
                csc(mat.symbolic(), real_array(py, vals, &[vals.len()])?)?,
            )?;
        }
        let k = m.stiffness.val();
        d.set_item(
            "K",
            csc(m.stiffness.symbolic(), complex_array(py, k, &[k.len()])?)?,
        )?;
        let ni = model.inputs.len();
        let mut b = vec![0.0; n * ni];
        for (j, input) in model.inputs.iter().enumerate() {
            match &input.kind {
                InputKind::Displacement { coord } => b[coord * ni + j] = 1.0,
                InputKind::Force { form } => {
                    for &(i, c) in &form.terms {
                        b[i * ni + j] += c;
                    }
                }
            }
        }
        d.set_item("B", real_array(py, &b, &[n, ni])?)?;
        d.set_item("coordinates", self.coordinates())?;
        let kinds: Vec<&str> = model
            .coords
            .iter()
            .map(|c| match c.kind {
                CoordKind::Mass => "mass",
                CoordKind::Node => "node",
                CoordKind::Input => "input",
            })
            .collect();
        d.set_item("kinds", kinds)?;
        d.set_item("n_free", model.n_free)?;
        d.set_item("inputs", self.inputs())?;
        Ok(d)
    }

    /// peaks(output=None, input=None, freqs_hz=None) -> dict with `peaks` and `notches`,
    /// lists of {frequency_hz, magnitude, db, singular}: the response's resonance peaks and
    /// antiresonance notches found on `freqs_hz` (Hz; default the model's sweep), seeded
    /// with the poles and zeros and refined by Brent's minimiser, as `qcar sweep` finds
    /// them.
    #[pyo3(signature = (output = None, input = None, freqs_hz = None))]
    fn peaks<'py>(
        &self,
        py: Python<'py>,
        output: Option<&str>,
        input: Option<&str>,
        freqs_hz: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (o, i) = self.channel(output, input)?;
        let grid = frequencies(&self.model, freqs_hz)?;
        let model = &self.model;
        let found = py.detach(|| {
            let r = roots(model, o, i);
            extrema(model, o, i, &grid, &r)
        })?;
        let d = PyDict::new(py);
        d.set_item("output", &model.outputs[o].name)?;
        d.set_item("input", &model.inputs[i].name)?;
        extrema_lists(py, &d, &found)?;
        Ok(d)
    }

    /// with_params(**set) -> Model: this model's file recompiled with more overrides
    /// (`m.with_params(ks="30 kN/m")`); the new ones win over the ones it was loaded with.
    #[pyo3(signature = (**set))]
    fn with_params(&self, set: Option<&Bound<'_, PyDict>>) -> PyResult<PyModel> {
        let extra = settings(set)?;
        let loaded = self.project.compile(&extra, true).map_err(load_error)?;
        let mut project = self.project.clone();
        project.add_settings(&extra);
        Ok(PyModel {
            project,
            model: loaded.model,
            sources: loaded.sources,
        })
    }
}

/// load(path, case=None, set=None) -> Model
///
/// Reads and compiles a .qcar file (and its imports) as `qcar` does: `path` may be
/// `FILE@CASE`; `case` names one of its cases; `set` overrides params, a dict of name ->
/// expression text (`{"ks": "30 kN/m", "beta": 4}`; a number is a bare number, refused
/// for a param with a dimension). An invalid model raises QcarError whose message is the
/// rendered diagnostics (file:line:col, the source line, the hint); warnings are issued
/// with `warnings.warn` and kept in `Model.warnings`.
#[pyfunction]
#[pyo3(signature = (path, case = None, set = None))]
fn load(
    py: Python<'_>,
    path: &str,
    case: Option<&str>,
    set: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyModel> {
    let project = open(path, case, set)?;
    let loaded = py
        .detach(|| project.compile(&[], true))
        .map_err(load_error)?;
    let model = PyModel {
        project,
        model: loaded.model,
        sources: loaded.sources,
    };
    let rendered = model.warnings();
    if !rendered.is_empty() {
        let warnings = py.import("warnings")?;
        for w in rendered {
            warnings.call_method1("warn", (w.trim_end().to_string(),))?;
        }
    }
    Ok(model)
}

/// study(path, param, values, case=None, set=None, output=None, input=None, freqs_hz=None)
/// -> list of dicts, one per value
///
/// A parameter study as `qcar sweep --param` makes it: the model compiled at each value
/// of `param` (a string expression such as "20 kN/m" or a number, as in `set`), and for
/// each: `value` (the param's value, SI), `poles` and `zeros` (complex numpy arrays,
/// rad/s), `peaks` and `notches` of the channel (output, input) on `freqs_hz` (Hz;
/// default the model's sweep).
#[pyfunction]
#[pyo3(signature = (path, param, values, case = None, set = None, output = None, input = None, freqs_hz = None))]
#[allow(clippy::too_many_arguments)]
fn study<'py>(
    py: Python<'py>,
    path: &str,
    param: &str,
    values: &Bound<'py, PyAny>,
    case: Option<&str>,
    set: Option<&Bound<'py, PyDict>>,
    output: Option<&str>,
    input: Option<&str>,
    freqs_hz: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let project = open(path, case, set)?;
    let base = project.compile(&[], true).map_err(load_error)?.model;
    let (o, i) = pick(&base, output, input)?;
    let (oname, iname) = (base.outputs[o].name.clone(), base.inputs[i].name.clone());
    let grid = frequencies(&base, freqs_hz)?;
    let texts: Vec<String> = values
        .try_iter()?
        .map(|v| value_text(&v?))
        .collect::<PyResult<_>>()?;
    let arg = format!("{param}={}", texts.join(","));
    let out = PyList::empty(py);
    for text in &texts {
        let setting = Setting::value_of(STUDY, &arg, param, text.clone(), text.clone());
        let row = py.detach(|| -> Result<_, PyErr> {
            let model = project
                .compile(std::slice::from_ref(&setting), false)
                .map_err(load_error)?
                .model;
            let (o, i) = analysis::channel(&model, &oname, Some(&iname)).map_err(eigen_error)?;
            let r = roots(&model, o, i);
            let found = extrema(&model, o, i, &grid, &r)?;
            Ok((model, r, found))
        })?;
        let (model, (poles, zeros), found) = row;
        let d = PyDict::new(py);
        d.set_item("text", text)?;
        d.set_item("value", model.param(param).map(|p| p.value))?;
        let poles = poles.map_err(eigen_error)?;
        let zeros = zeros.map_err(eigen_error)?;
        d.set_item("poles", complex_array(py, &poles, &[poles.len()])?)?;
        d.set_item("zeros", complex_array(py, &zeros, &[zeros.len()])?)?;
        extrema_lists(py, &d, &found)?;
        out.append(d)?;
    }
    Ok(out)
}

/// compare(a, b, output=None, input=None, freqs_hz=None, factor=2.0) -> dict
///
/// Where model A's |T| is below model B's, as `qcar compare`: `better` (bands where
/// |A| < |B|) and `factor_bands` (|A| <= |B| / factor), each a list of (lo_hz, hi_hz);
/// `max_ratio` and `min_ratio` ({frequency_hz, ratio}). The grid `freqs_hz` defaults to
/// A's sweep; the band edges are refined by root finding.
#[pyfunction]
#[pyo3(signature = (a, b, output = None, input = None, freqs_hz = None, factor = 2.0))]
fn compare<'py>(
    py: Python<'py>,
    a: &PyModel,
    b: &PyModel,
    output: Option<&str>,
    input: Option<&str>,
    freqs_hz: Option<&Bound<'py, PyAny>>,
    factor: f64,
) -> PyResult<Bound<'py, PyDict>> {
    if !(factor.is_finite() && factor > 0.0) {
        return Err(error(format!("factor {factor}: a positive number")));
    }
    let (oa, ia) = a.channel(output, input)?;
    let oname = a.model.outputs[oa].name.clone();
    let iname = a.model.inputs[ia].name.clone();
    let (ob, ib) = analysis::channel(&b.model, &oname, Some(&iname)).map_err(eigen_error)?;
    let grid = frequencies(&a.model, freqs_hz)?;
    let c = py
        .detach(|| {
            analysis::compare_channels((&a.model, oa, ia), (&b.model, ob, ib), &grid, factor)
        })
        .map_err(|e| error(e.to_string()))?;
    let bands = |list: &[analysis::Band]| -> Vec<(f64, f64)> {
        list.iter().map(|b| (b.lo_hz, b.hi_hz)).collect()
    };
    let point = |p: &Option<analysis::RatioPoint>| -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(p) = p else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("frequency_hz", p.frequency_hz)?;
        d.set_item("ratio", p.ratio)?;
        Ok(Some(d))
    };
    let d = PyDict::new(py);
    d.set_item("output", oname)?;
    d.set_item("input", iname)?;
    d.set_item("better", bands(&c.better))?;
    d.set_item("factor", c.factor)?;
    d.set_item("factor_bands", bands(&c.factor_bands))?;
    d.set_item("max_ratio", point(&c.max_ratio)?)?;
    d.set_item("min_ratio", point(&c.min_ratio)?)?;
    Ok(d)
}

/// tune(model, param, target_hz, root="zero", output=None, input=None, range=None) -> dict
///
/// The value of `param` (SI) that puts a zero of the channel (output, input), or a pole
/// with `root="pole"`, at `target_hz` (its natural frequency |s| / 2 pi, Hz), as `qcar
/// tune --zero-at` / `--pole-at`: the search starts at the param's value in `model` and
/// widens by factors of 2, or scans `range` = (lo, hi) in SI when given; the root is
/// placed to 1e-9 relative. Returns `value`, `achieved_hz` and `evaluations`.
#[pyfunction]
#[pyo3(signature = (model, param, target_hz, root = "zero", output = None, input = None, range = None))]
#[allow(clippy::too_many_arguments)]
fn tune<'py>(
    py: Python<'py>,
    model: &PyModel,
    param: &str,
    target_hz: f64,
    root: &str,
    output: Option<&str>,
    input: Option<&str>,
    range: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    if !(target_hz.is_finite() && target_hz > 0.0) {
        return Err(error(format!(
            "target_hz {target_hz}: a frequency in Hz, > 0"
        )));
    }
    let target = match root {
        "zero" => {
            let (o, i) = model.channel(output, input)?;
            analysis::TuneTarget::Zero {
                output: o,
                input: i,
            }
        }
        "pole" => analysis::TuneTarget::Pole,
        other => return Err(error(format!("root {other:?}: \"zero\" or \"pole\""))),
    };
    let Some(p) = model.model.param(param) else {
        let names: Vec<&str> = model.model.params.iter().map(|p| p.name.as_str()).collect();
        return Err(error(format!(
            "unknown param `{param}` (the model's params: {})",
            qcar::syntax::name_list(&names)
        )));
    };
    let (start, dim) = (p.value, p.dim);
    let project = &model.project;
    let build = |value: f64| -> Result<Model, String> {
        // Never through text that cannot hold it (`inf` would read back as a name).
        if !value.is_finite() {
            return Err("the search reached a value beyond the range of double precision".into());
        }
        let text = qcar::load::si_text(value, dim);
        let setting = Setting::value_of(TUNE, param, param, text.clone(), text);
        project
            .compile(&[setting], false)
            .map(|l| l.model)
            .map_err(|e| match e {
                LoadError::Usage(m) => m,
                LoadError::Invalid { .. } => "the model does not compile".to_string(),
            })
    };
    let tuned = py
        .detach(|| analysis::tune(build, start, range, target_hz, target))
        .map_err(|e| error(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("value", tuned.value)?;
    d.set_item("achieved_hz", tuned.achieved_hz)?;
    d.set_item("evaluations", tuned.evaluations)?;
    Ok(d)
}

/// qcar: compile .qcar models of linear lumped mechanical networks and analyse them.
/// Frequencies are in Hz (`freqs_hz`, `frequency_hz`), poles and zeros in rad/s.
#[pymodule]
#[pyo3(name = "qcar")]
fn qcar_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("QcarError", m.py().get_type::<QcarError>())?;
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
