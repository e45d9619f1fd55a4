//! The decoder: reads an `.rrd` back with rerun's own decoder (`re_log_encoding`) and
//! summarises it, for tests and for `feasible plot`.
//!
//! Decoding is tolerant: a file cut short (a killed recorder) decodes up to its last
//! complete message; an undecodable message stops decoding and is reported in
//! [`RecordingSummary::decode_error`], with what was read before it kept.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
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
    // rerun's decoder trusts the length in each frame header and reserves that much memory
    // (a damaged length aborts the process), so the framing is checked here first and the
    // decoder only sees the well-formed prefix.
    let frames = scan_frames(&mut file, bytes_total).map_err(|source| RecordError::Open {
        path: path.to_path_buf(),
        source,
    })?;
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
        DecoderApp::decode_eager(BufReader::new(file.take(frames.valid_len)))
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
    if let Some(fault) = frames.fault {
        summary.decode_error.get_or_insert(fault);
    }
    // The footer (rerun's chunk manifest) is parsed here; damaged bytes in it can panic too.
    match catch_unwind(AssertUnwindSafe(|| decoder.rrd_manifests())) {
        Ok(Ok(manifests)) => summary.complete = !manifests.is_empty(),
        Ok(Err(e)) => {
            summary.decode_error.get_or_insert(format!("footer: {e}"));
        }
        Err(panic) => {
            summary.decode_error.get_or_insert(format!(
                "reading the footer panicked on damaged data: {}",
                panic_text(panic.as_ref())
            ));
        }
    }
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

/// Result of walking the rrd framing without decoding.
struct Frames {
    /// Bytes from the start that are whole, well-formed frames.
    valid_len: u64,
    /// Why the walk stopped before the end of the file, if it was not a cut tail.
    fault: Option<String>,
}

/// Walks `StreamHeader (12 bytes) { MessageHeader (kind u64, len u64) payload }*` and, after
/// an `End` message, the 32-byte stream footer (and possibly a further stream). A frame
/// that runs past the end of the file is a cut tail (no fault); an unknown kind or a bad
/// stream header is a fault.
fn scan_frames<R: Read + Seek>(r: &mut R, total: u64) -> std::io::Result<Frames> {
    const STREAM_HEADER: u64 = 12;
    const MESSAGE_HEADER: u64 = 16;
    const STREAM_FOOTER: u64 = 32;
    const KIND_END: u64 = 0;
    const KIND_MAX: u64 = 3;

    let mut pos = 0u64;
    let mut valid_len = 0u64;
    let mut in_stream = false;
    loop {
        if !in_stream {
            if pos == total || pos + STREAM_HEADER > total {
                return Ok(Frames {
                    valid_len: if pos == total { total } else { valid_len },
                    fault: None,
                });
            }
            r.seek(SeekFrom::Start(pos))?;
            let mut magic = [0u8; 4];
            r.read_exact(&mut magic)?;
            if magic != re_log_encoding::RRD_FOURCC
                && !re_log_encoding::OLD_RRD_FOURCC.contains(&magic)
            {
                return Ok(Frames {
                    valid_len,
                    fault: Some(format!("no stream header at byte {pos}")),
                });
            }
            pos += STREAM_HEADER;
            valid_len = pos;
            in_stream = true;
            continue;
        }
        if pos + MESSAGE_HEADER > total {
            return Ok(Frames {
                valid_len,
                fault: None,
            });
        }
        r.seek(SeekFrom::Start(pos))?;
        let mut header = [0u8; 16];
        r.read_exact(&mut header)?;
        let mut word = [0u8; 8];
        word.copy_from_slice(&header[..8]);
        let kind = u64::from_le_bytes(word);
        word.copy_from_slice(&header[8..]);
        let len = u64::from_le_bytes(word);
        if kind > KIND_MAX {
            return Ok(Frames {
                valid_len,
                fault: Some(format!("unknown message kind {kind} at byte {pos}")),
            });
        }
        let trailer = if kind == KIND_END { STREAM_FOOTER } else { 0 };
        let end = (pos + MESSAGE_HEADER)
            .checked_add(len)
            .and_then(|e| e.checked_add(trailer));
        match end {
            Some(end) if end <= total => {
                pos = end;
                valid_len = end;
                if kind == KIND_END {
                    in_stream = false;
                }
            }
            // Runs past the end: a cut tail, unless the length is absurd.
            _ => {
                let fault = (len > total).then(|| {
                    format!("message at byte {pos} claims {len} bytes, the file has {total}")
                });
                return Ok(Frames { valid_len, fault });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn frame(kind: u64, len: u64) -> Vec<u8> {
        let mut v = kind.to_le_bytes().to_vec();
        v.extend_from_slice(&len.to_le_bytes());
        v.extend(std::iter::repeat_n(
            0u8,
            usize::try_from(len).unwrap_or(0).min(64),
        ));
        v
    }

    fn stream() -> Vec<u8> {
        let mut v = b"RRF2".to_vec();
        v.extend_from_slice(&[0u8; 8]);
        v
    }

    #[test]
    fn framing_walk_finds_cut_tails_and_absurd_lengths() -> std::io::Result<()> {
        // header (12) + two messages of 16 + 10 and 16 + 5 bytes = 59 bytes, all valid.
        let mut v = stream();
        v.extend(frame(2, 10));
        v.extend(frame(1, 5));
        let f = scan_frames(&mut Cursor::new(&v), v.len() as u64)?;
        assert_eq!((f.valid_len, f.fault), (59, None));

        // Cut in the middle of the second message: valid up to the first (12 + 26 = 38).
        let f = scan_frames(&mut Cursor::new(&v[..50]), 50)?;
        assert_eq!((f.valid_len, f.fault), (38, None));

        // A length larger than the whole file is damage, not a cut.
        let mut bad = stream();
        bad.extend(frame(2, 98_956_046_501_001));
        let f = scan_frames(&mut Cursor::new(&bad), bad.len() as u64)?;
        assert_eq!(f.valid_len, 12);
        assert!(f.fault.is_some_and(|m| m.contains("claims")));

        // End message (kind 0) with its 32-byte stream footer, then nothing: complete.
        let mut done = stream();
        done.extend(frame(0, 4));
        done.extend([0u8; 32]);
        let f = scan_frames(&mut Cursor::new(&done), done.len() as u64)?;
        assert_eq!((f.valid_len, f.fault), (done.len() as u64, None));
        Ok(())
    }
}
