//! Stage two's network on ONNX Runtime (`ort`, the library loaded at run
//! time): crops in, the probability that each is a sensor out. Loading
//! checks everything a wrong file could get wrong (the library, the model,
//! its input and output) and says what to do; scoring does no I/O.

use super::crop::CROP_PX;
use ort::session::Session;
use ort::value::{Tensor, TensorElementType};
use std::path::{Path, PathBuf};

/// The ONNX Runtime rover is built and tested against (PyPI's wheel).
pub const ORT_VERSION: &str = "1.31.1";
/// Where the README's set-up puts it, from the rover folder.
pub const ORT_LOCAL_PATH: &str = ".ort/onnxruntime/capi/libonnxruntime.so.1.31.1";

/// The set-up line a missing library's message gives.
pub fn ort_install_hint() -> String {
    format!(
        "install it from the rover folder with `pip install --no-deps --target .ort onnxruntime=={ORT_VERSION}` (the README's set-up does), or point ORT_DYLIB_PATH at a libonnxruntime.so {ORT_VERSION}"
    )
}

/// Where to load ONNX Runtime from: `ORT_DYLIB_PATH` if set, else as it was at
/// build time (`.cargo/config.toml` sets it to the rover folder's `.ort`),
/// else `.ort` under `workspace`.
pub fn find_onnxruntime(workspace: &Path) -> Result<PathBuf, String> {
    // One the user names is the one: a wrong path is an error, not a fallback.
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!(
                "ORT_DYLIB_PATH names {}, which is not a file; {}",
                p.display(),
                ort_install_hint()
            ))
        };
    }
    let mut tried = Vec::new();
    let candidates = [
        option_env!("ORT_DYLIB_PATH").map(PathBuf::from),
        Some(workspace.join(ORT_LOCAL_PATH)),
    ];
    for c in candidates.into_iter().flatten() {
        if c.is_file() {
            return Ok(c);
        }
        tried.push(c.display().to_string());
    }
    Err(format!(
        "the ONNX Runtime library is missing (looked at {}); {}",
        tried.join(", "),
        ort_install_hint()
    ))
}

/// Only one ONNX Runtime environment may exist in a process.
fn environment(library: &Path) -> Result<ort::environment::Environment, String> {
    static ENV: std::sync::OnceLock<Result<ort::environment::Environment, String>> =
        std::sync::OnceLock::new();
    ENV.get_or_init(|| {
        let builder = ort::init_from(library)
            .map_err(|e| format!("cannot load ONNX Runtime from {}: {e}", library.display()))?;
        builder
            .with_name("rover")
            .build()
            .map_err(|e| format!("cannot start ONNX Runtime: {e}"))
    })
    .clone()
}

pub struct SensorClassifier {
    session: Session,
    input: String,
}

impl SensorClassifier {
    /// Load the model `bytes` (named `model` in messages) with the ONNX
    /// Runtime at `library`, on one thread.
    pub fn load(library: &Path, model: &Path, bytes: &[u8]) -> Result<SensorClassifier, String> {
        let env = environment(library)?;
        let bad = |e: ort::Error| format!("{} is not a usable ONNX model: {e}", model.display());
        let mut builder = Session::builder(&env).map_err(bad)?;
        builder = builder
            .with_intra_threads(1)
            .map_err(|e| bad(e.into()))?
            .with_inter_threads(1)
            .map_err(|e| bad(e.into()))?;
        let session = builder.commit_from_memory(bytes).map_err(bad)?;
        let (Some(input), Some(output)) = (session.inputs().first(), session.outputs().first())
        else {
            return Err(format!(
                "{} has no input or no output; rover feeds `[N, 3, {CROP_PX}, {CROP_PX}]` crops and reads one score each",
                model.display()
            ));
        };
        let want = [3, CROP_PX as i64, CROP_PX as i64];
        let shape_ok = input.dtype().tensor_type() == Some(TensorElementType::Float32)
            && input
                .dtype()
                .tensor_shape()
                .is_some_and(|s| s.len() == 4 && s[1..] == want);
        if !shape_ok {
            return Err(format!(
                "{} takes `{}` as {}, but rover feeds float32 [N, 3, {CROP_PX}, {CROP_PX}] crops",
                model.display(),
                input.name(),
                input.dtype()
            ));
        }
        if output.dtype().tensor_type() != Some(TensorElementType::Float32) {
            return Err(format!(
                "{} gives `{}` as {}, but rover reads one float32 score per crop",
                model.display(),
                output.name(),
                output.dtype()
            ));
        }
        Ok(SensorClassifier {
            input: input.name().to_string(),
            session,
        })
    }

    /// The probability that each crop (`CROP_PX`² × 3 RGB bytes) is a sensor.
    pub fn scores(&mut self, crops: &[Vec<u8>]) -> Result<Vec<f32>, String> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let data = super::crop::to_tensor(crops);
        let shape = [crops.len(), 3, CROP_PX, CROP_PX];
        let tensor = Tensor::from_array((shape, data)).map_err(|e| e.to_string())?;
        let outputs = self
            .session
            .run(ort::inputs![self.input.as_str() => tensor])
            .map_err(|e| format!("the sensor model failed: {e}"))?;
        let (_, scores) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| format!("the sensor model's output: {e}"))?;
        if scores.len() != crops.len() {
            return Err(format!(
                "the sensor model gave {} scores for {} crops",
                scores.len(),
                crops.len()
            ));
        }
        Ok(scores.to_vec())
    }
}
