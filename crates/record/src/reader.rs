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
use re_log_types::{EntityPath, EntityPathPart, LogMsg, StoreKind, TimelineName};
use re_sdk_types::ComponentIdentifier;
use re_sdk_types::archetypes::{Scalars, TextLog};
use re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, TimePanelBlueprint, ViewBlueprint, ViewContents, ViewportBlueprint,
};
use re_sdk_types::blueprint::components::RootContainer;

use crate::error::RecordError;
use crate::schema::{SERIES_KEYS_COMPONENT, TIMELINE_STEP};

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
    /// Every `Scalars` series on the `step` timeline: series path -> `(k, value)` sorted
    /// by `k`. The series path of an entity that names its series (`/state/q` with one
    /// series per joint) is `<entity>/<name>` (e.g. `/state/q/shoulder`, built with
    /// [`crate::entity`]); that of an entity with one unnamed series is the entity path.
    pub scalars: BTreeMap<String, Vec<(i64, f64)>>,
    /// The names of the series of each entity that names them, in instance order.
    pub series_keys: BTreeMap<String, Vec<String>>,
    /// Every `TextLog` on the `step` timeline: path -> `(k, text)` sorted by `k`.
    pub texts: BTreeMap<String, Vec<(i64, String)>>,
    /// The blueprint store of the file, if it has one.
    pub blueprint: Option<BlueprintSummary>,
    /// Scalar rows of the recording store before they are split into series:
    /// entity -> `(k, values)`.
    raw_scalars: BTreeMap<String, Vec<(i64, Vec<f64>)>>,
}

/// A view of the blueprint.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlueprintView {
    /// rerun's view class (`TimeSeries`, `3D`, `TextLog`, `TextDocument`, ...).
    pub class: String,
    /// The title.
    pub name: String,
    /// The space origin (an entity path).
    pub origin: String,
    /// The query expressions, `$origin` as written.
    pub contents: Vec<String>,
}

impl BlueprintView {
    /// The entity paths of `entities` that the view's query includes (`+ path`, `path`,
    /// `path/**`; `- ...` excludes; `$origin` expanded).
    pub fn shows<'a>(&self, entities: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
        let rules: Vec<(bool, String)> = self
            .contents
            .iter()
            .map(|q| {
                let q = q.trim();
                let (include, q) = match q.strip_prefix('-') {
                    Some(rest) => (false, rest.trim()),
                    None => (true, q.strip_prefix('+').unwrap_or(q).trim()),
                };
                let origin = self.origin.trim_end_matches('/');
                (include, q.replace("$origin", origin))
            })
            .collect();
        let matches = |rule: &str, path: &str| match rule.strip_suffix("/**") {
            Some(prefix) => {
                path == prefix
                    || prefix.is_empty()
                    || path
                        .strip_prefix(prefix)
                        .is_some_and(|rest| rest.starts_with('/'))
            }
            None => path == rule,
        };
        entities
            .into_iter()
            .filter(|p| {
                let mut shown = false;
                for (include, rule) in &rules {
                    if matches(rule, p) {
                        shown = *include;
                    }
                }
                shown
            })
            .collect()
    }
}

/// A container of the blueprint.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlueprintContainer {
    /// `Tabs`, `Horizontal`, `Vertical` or `Grid`.
    pub kind: String,
    /// Its children, as blueprint paths (`view/<id>`, `container/<id>`).
    pub contents: Vec<String>,
}

/// The blueprint store of a recording, decoded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlueprintSummary {
    /// Its application id (the viewer applies it to recordings with the same id).
    pub application_id: String,
    /// The activation command: make it active now, make it the application's default.
    pub activation: Option<(bool, bool)>,
    /// The time panel's timeline.
    pub timeline: Option<String>,
    /// The root container (`container/<id>`).
    pub root: Option<String>,
    /// Containers by blueprint path (`container/<id>`).
    pub containers: BTreeMap<String, BlueprintContainer>,
    /// Views by blueprint path (`view/<id>`).
    pub views: BTreeMap<String, BlueprintView>,
}

impl BlueprintSummary {
    /// The views reachable from the root container, depth first in layout order.
    pub fn views_in_layout(&self) -> Vec<&BlueprintView> {
        let mut out = Vec::new();
        let mut stack: Vec<&str> = self.root.iter().map(String::as_str).collect();
        let mut seen = 0usize;
        while let Some(node) = stack.pop() {
            seen += 1;
            if seen > self.containers.len() + self.views.len() + 1 {
                break; // a cycle: damaged data
            }
            if let Some(v) = self.views.get(node) {
                out.push(v);
            } else if let Some(c) = self.containers.get(node) {
                stack.extend(c.contents.iter().rev().map(String::as_str));
            }
        }
        out
    }

    /// The first view in layout order titled `name`.
    pub fn view_named(&self, name: &str) -> Option<&BlueprintView> {
        self.views_in_layout().into_iter().find(|v| v.name == name)
    }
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

    /// The series of an entity in instance order: `(name, series)` (a one-series entity
    /// without names: its path's last part).
    pub fn series_of<'a>(&'a self, entity: &str) -> Vec<(&'a str, &'a [(i64, f64)])> {
        match self.series_keys.get(entity) {
            Some(keys) => keys
                .iter()
                .filter_map(|k| {
                    let path = series_path(entity, k);
                    Some((k.as_str(), self.scalars.get(&path)?.as_slice()))
                })
                .collect(),
            None => self
                .scalars
                .get_key_value(entity)
                .map(|(path, s)| (path.rsplit('/').next().unwrap_or(path), s.as_slice()))
                .into_iter()
                .collect(),
        }
    }

    /// The mode word of every step: `/mode/code` gives the steps, `/mode/text` (logged when
    /// the mode changes) the word in force at each. `None` without those entities.
    pub fn modes(&self) -> Option<Vec<(i64, String)>> {
        let codes = self.scalar_series("/mode/code")?;
        let texts = self.text_series("/mode/text")?;
        let mut out = Vec::with_capacity(codes.len());
        let mut i = 0usize;
        let mut word: Option<&str> = None;
        for &(k, _) in codes {
            while let Some((kt, w)) = texts.get(i)
                && *kt <= k
            {
                word = Some(w);
                i += 1;
            }
            if let Some(w) = word {
                out.push((k, w.to_string()));
            }
        }
        Some(out)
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
        series_keys: SERIES_KEYS_COMPONENT.into(),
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
    split_scalars(&mut summary);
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
    series_keys: ComponentIdentifier,
}

/// The series path of series `key` of `entity` (display form).
fn series_path(entity: &str, key: &str) -> String {
    EntityPath::parse_forgiving(entity)
        .join(&EntityPath::new(vec![EntityPathPart::new(key)]))
        .to_string()
}

/// Splits the collected scalar rows into per-series vectors: value `i` of an entity's
/// rows goes to its `i`-th named series, a value beyond the named ones (or of an entity
/// without names) to the series named by its index, the first value of an unnamed
/// entity to the entity itself.
fn split_scalars(summary: &mut RecordingSummary) {
    for (entity, rows) in std::mem::take(&mut summary.raw_scalars) {
        let keys = summary.series_keys.get(&entity);
        let widest = rows.iter().map(|(_, v)| v.len()).max().unwrap_or(0);
        let named = keys.map_or(0, Vec::len);
        for i in 0..widest.max(named) {
            let path = match keys {
                Some(keys) => match keys.get(i) {
                    Some(key) => series_path(&entity, key),
                    None => series_path(&entity, &i.to_string()),
                },
                None if i == 0 => entity.clone(),
                None => series_path(&entity, &i.to_string()),
            };
            let series = rows.iter().filter_map(|(k, v)| Some((*k, *v.get(i)?)));
            summary.scalars.entry(path).or_default().extend(series);
        }
    }
}

/// Adds one decoded message to the summary.
fn add_message(summary: &mut RecordingSummary, msg: LogMsg, keys: &Keys) -> Result<(), String> {
    match msg {
        LogMsg::SetStoreInfo(info) => {
            let id = info.info.application_id().to_string();
            if info.info.store_id.kind() == StoreKind::Blueprint {
                summary
                    .blueprint
                    .get_or_insert_with(Default::default)
                    .application_id = id;
            } else {
                summary.application_id = Some(id);
            }
        }
        LogMsg::ArrowMsg(store, arrow) => {
            let chunk = match Chunk::from_arrow_msg(&arrow) {
                Ok(c) => c,
                Err(e) => {
                    return Err(format!("chunk {}: {e}", arrow.chunk_id));
                }
            };
            if store.kind() == StoreKind::Blueprint {
                add_blueprint_chunk(
                    summary.blueprint.get_or_insert_with(Default::default),
                    &chunk,
                );
                return Ok(());
            }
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
                if chunk.components().contains_component(keys.series_keys) {
                    let names: Vec<String> = chunk
                        .iter_slices::<String>(keys.series_keys)
                        .last()
                        .map(|v| v.iter().map(ToString::to_string).collect())
                        .unwrap_or_default();
                    summary.series_keys.insert(entity, names);
                }
                return Ok(());
            }
            if chunk.components().contains_component(keys.scalar) {
                let ks = chunk
                    .iter_component_indices(keys.step, keys.scalar)
                    .map(|(t, _)| t.as_i64());
                let vs = chunk.iter_slices::<f64>(keys.scalar);
                let out = summary.raw_scalars.entry(entity.clone()).or_default();
                for (k, v) in ks.zip(vs) {
                    out.push((k, v.to_vec()));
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
        LogMsg::BlueprintActivationCommand(cmd) => {
            summary
                .blueprint
                .get_or_insert_with(Default::default)
                .activation = Some((cmd.make_active, cmd.make_default));
        }
    }
    Ok(())
}

/// The last value of a text component in `chunk`, all its instances.
fn texts(chunk: &Chunk, component: ComponentIdentifier) -> Option<Vec<String>> {
    chunk
        .iter_slices::<String>(component)
        .last()
        .map(|v| v.iter().map(ToString::to_string).collect())
}

fn add_blueprint_chunk(bp: &mut BlueprintSummary, chunk: &Chunk) {
    let path = chunk.entity_path().to_string();
    let path = path.trim_start_matches('/');
    let first = |c: ComponentIdentifier| texts(chunk, c).and_then(|v| v.into_iter().next());
    if let Some(view) = path.strip_suffix("/ViewContents") {
        if let Some(q) = texts(chunk, ViewContents::descriptor_query().component) {
            bp.views.entry(view.to_string()).or_default().contents = q;
        }
        return;
    }
    if path.starts_with("view/") {
        let v = bp.views.entry(path.to_string()).or_default();
        if let Some(c) = first(ViewBlueprint::descriptor_class_identifier().component) {
            v.class = c;
        }
        if let Some(n) = first(ViewBlueprint::descriptor_display_name().component) {
            v.name = n;
        }
        if let Some(o) = first(ViewBlueprint::descriptor_space_origin().component) {
            v.origin = o;
        }
    } else if path.starts_with("container/") {
        let c = bp.containers.entry(path.to_string()).or_default();
        if let Some(kind) = chunk
            .iter_slices::<u8>(ContainerBlueprint::descriptor_container_kind().component)
            .last()
            .and_then(|v| v.first().copied())
        {
            c.kind = match kind {
                1 => "Tabs",
                2 => "Horizontal",
                3 => "Vertical",
                4 => "Grid",
                _ => "unknown",
            }
            .to_string();
        }
        if let Some(contents) = texts(chunk, ContainerBlueprint::descriptor_contents().component) {
            c.contents = contents;
        }
    } else if path == "viewport" {
        let component = ViewportBlueprint::descriptor_root_container().component;
        if let Some(root) = chunk
            .iter_component::<RootContainer>(component)
            .last()
            .and_then(|item| item.as_slice().first().cloned())
        {
            let b: [u8; 16] = root.0.into();
            let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
            bp.root = Some(format!(
                "container/{}-{}-{}-{}-{}",
                &hex[..8],
                &hex[8..12],
                &hex[12..16],
                &hex[16..20],
                &hex[20..]
            ));
        }
    } else if path == "time_panel" {
        // The play state comes in a chunk of its own, without a timeline.
        if let Some(t) = first(TimePanelBlueprint::descriptor_timeline().component) {
            bp.timeline = Some(t);
        }
    }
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
