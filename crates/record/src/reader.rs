//! The decoder: reads an `.rrd` back with rerun's own decoder (`re_log_encoding`) and
//! summarises it, for tests and for `feasible plot`.
//!
//! Decoding is tolerant: a file cut short (a killed recorder) decodes up to its last
//! complete message; an undecodable message stops decoding and is reported in
//! [`RecordingSummary::decode_error`], with what was read before it kept.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read as _, Seek as _, SeekFrom};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use re_chunk::Chunk;
use re_log_encoding::DecoderApp;
use re_log_types::{LogMsg, TimelineName};
use re_sdk_types::ComponentIdentifier;
use re_sdk_types::archetypes::{Scalars, TextLog};

use crate::error::RecordError;
use crate::schema::TIMELINE_STEP;

/// What was logged at one entity path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EntitySummary {
    /// Number of chunks (rerun messages) for this entity.
    pub chunks: usize,
    /// Rows logged on the timelines (one per step for a per-step series).
    pub temporal_rows: usize,
    /// Static rows (styling, geometry).
    pub static_rows: usize,
    /// Component identifiers seen (e.g. `Scalars:scalars`).
    pub components: Vec<String>,
}

/// The contents of a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingSummary {
    /// The file read.
    pub path: PathBuf,
    /// File size in bytes.
    pub bytes_total: u64,
    /// Bytes consumed by complete messages; less than `bytes_total` when the tail is cut.
    pub bytes_decoded: u64,
    /// Whether the end-of-stream footer was read (`false` for a killed recorder).
    pub complete: bool,
    /// The first decoding error, if decoding stopped early.
    pub decode_error: Option<String>,
    /// Messages decoded (store info + data chunks).
    pub messages: usize,
    /// Application id (the scenario name) from the store info.
    pub application_id: Option<String>,
    /// Per entity path (rerun display form, e.g. `/state/q/shoulder`).
    pub entities: BTreeMap<String, EntitySummary>,
    /// Every `Scalars` series on the `step` timeline: path -> `(k, value)` sorted by `k`.
    pub scalars: BTreeMap<String, Vec<(i64, f64)>>,
    /// Every `TextLog` on the `step` timeline: path -> `(k, text)` sorted by `k`.
    pub texts: BTreeMap<String, Vec<(i64, String)>>,
}

impl RecordingSummary {
    /// Whether anything was logged at `path` (display form, see [`crate::entity`]).
    pub fn has_entity(&self, path: &str) -> bool {
        self.entities.contains_key(path)
    }

    /// The scalar series at `path`, `(k, value)` sorted by step.
    pub fn scalar_series(&self, path: &str) -> Option<&[(i64, f64)]> {
        self.scalars.get(path).map(Vec::as_slice)
    }

    /// The text log at `path`, `(k, text)` sorted by step.
    pub fn text_series(&self, path: &str) -> Option<&[(i64, String)]> {
        self.texts.get(path).map(Vec::as_slice)
    }

    /// Entity paths that start with `prefix` (e.g. `/state/q/`).
    pub fn entities_under<'a>(&'a self, prefix: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.entities
            .keys()
            .filter(move |p| p.starts_with(prefix))
            .map(String::as_str)
    }
}

/// Reads and summarises the recording at `path`.
///
/// Errors only when the file cannot be opened or does not start like an rrd stream; a
/// damaged or cut tail is reported in the summary instead.
pub fn read_recording(path: &Path) -> Result<RecordingSummary, RecordError> {
    let file = File::open(path).map_err(|source| RecordError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let bytes_total = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut magic = [0u8; 4];
    let mut file = file;
    let magic_ok = file.read_exact(&mut magic).is_ok()
        && (magic == re_log_encoding::RRD_FOURCC
            || re_log_encoding::OLD_RRD_FOURCC.contains(&magic));
    if !magic_ok {
        return Err(RecordError::Decode {
            path: path.to_path_buf(),
            message: format!(
                "it does not start with rerun's magic bytes {:?} ({bytes_total} bytes long)",
                String::from_utf8_lossy(&re_log_encoding::RRD_FOURCC)
            ),
        });
    }
    file.seek(SeekFrom::Start(0))
        .map_err(|source| RecordError::Open {
            path: path.to_path_buf(),
            source,
        })?;
    let mut summary = RecordingSummary {
        path: path.to_path_buf(),
        bytes_total,
        ..RecordingSummary::default()
    };
    // rerun's decoder (arrow IPC underneath) can panic on damaged bytes; a damaged file is
    // data, not a bug, so the panic is caught and reported (the default hook still prints it).
    let mut decoder = match catch_unwind(AssertUnwindSafe(|| {
        DecoderApp::decode_eager(BufReader::new(file))
    })) {
        Ok(Ok(decoder)) => decoder,
        Ok(Err(e)) => {
            return Err(RecordError::Decode {
                path: path.to_path_buf(),
                message: e.to_string(),
            });
        }
        Err(panic) => {
            return Err(RecordError::Decode {
                path: path.to_path_buf(),
                message: format!("the decoder panicked: {}", panic_text(panic.as_ref())),
            });
        }
    };
    let keys = Keys {
        step: TimelineName::from_static_str(TIMELINE_STEP),
        scalar: Scalars::descriptor_scalars().component,
        text: TextLog::descriptor_text().component,
    };

    loop {
        let msg = match catch_unwind(AssertUnwindSafe(|| decoder.next())) {
            Ok(None) => break,
            Ok(Some(Ok(msg))) => msg,
            Ok(Some(Err(e))) => {
                summary.decode_error = Some(e.to_string());
                break;
            }
            Err(panic) => {
                summary.decode_error = Some(format!(
                    "the decoder panicked on damaged data after byte {}: {}",
                    decoder.num_bytes_processed(),
                    panic_text(panic.as_ref())
                ));
                break;
            }
        };
        summary.messages += 1;
        match catch_unwind(AssertUnwindSafe(|| add_message(&mut summary, msg, &keys))) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                summary.decode_error = Some(e);
                break;
            }
            Err(panic) => {
                summary.decode_error = Some(format!(
                    "reading a chunk panicked on damaged data: {}",
                    panic_text(panic.as_ref())
                ));
                break;
            }
        }
    }
    summary.bytes_decoded = decoder.num_bytes_processed();
    summary.complete = decoder
        .rrd_manifests()
        .map(|m| !m.is_empty())
        .unwrap_or(false);
    for series in summary.scalars.values_mut() {
        series.sort_by_key(|(k, _)| *k);
    }
    for series in summary.texts.values_mut() {
        series.sort_by_key(|(k, _)| *k);
    }
    Ok(summary)
}

/// Timeline and component keys used to pull series out of chunks.
struct Keys {
    step: TimelineName,
    scalar: ComponentIdentifier,
    text: ComponentIdentifier,
}

/// Adds one decoded message to the summary.
fn add_message(summary: &mut RecordingSummary, msg: LogMsg, keys: &Keys) -> Result<(), String> {
    match msg {
        LogMsg::SetStoreInfo(info) => {
            summary.application_id = Some(info.info.application_id().to_string());
        }
        LogMsg::ArrowMsg(_, arrow) => {
            let chunk = match Chunk::from_arrow_msg(&arrow) {
                Ok(c) => c,
                Err(e) => {
                    return Err(format!("chunk {}: {e}", arrow.chunk_id));
                }
            };
            let entity = chunk.entity_path().to_string();
            let entry = summary.entities.entry(entity.clone()).or_default();
            entry.chunks += 1;
            if chunk.is_static() {
                entry.static_rows += chunk.num_rows();
            } else {
                entry.temporal_rows += chunk.num_rows();
            }
            for c in chunk.components_identifiers() {
                let c = c.to_string();
                if !entry.components.contains(&c) {
                    entry.components.push(c);
                }
            }
            if chunk.is_static() {
                return Ok(());
            }
            if chunk.components().contains_component(keys.scalar) {
                let ks = chunk
                    .iter_component_indices(keys.step, keys.scalar)
                    .map(|(t, _)| t.as_i64());
                let vs = chunk.iter_slices::<f64>(keys.scalar);
                let out = summary.scalars.entry(entity.clone()).or_default();
                for (k, v) in ks.zip(vs) {
                    if let Some(v) = v.first() {
                        out.push((k, *v));
                    }
                }
            }
            if chunk.components().contains_component(keys.text) {
                let ks = chunk
                    .iter_component_indices(keys.step, keys.text)
                    .map(|(t, _)| t.as_i64());
                let vs = chunk.iter_slices::<String>(keys.text);
                let out = summary.texts.entry(entity).or_default();
                for (k, v) in ks.zip(vs) {
                    if let Some(v) = v.first() {
                        out.push((k, v.to_string()));
                    }
                }
            }
        }
        LogMsg::BlueprintActivationCommand(_) => {}
    }
    Ok(())
}

/// The text of a caught panic.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}
