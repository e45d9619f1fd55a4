//! Damaged recordings are reported, never a panic out of `read_recording`.
//!
//! Alone in its test binary because it silences the panic hook: rerun's decoder (arrow
//! IPC underneath) panics on some damaged bytes, `read_recording` catches that.

use feasible_record::{
    RecordError, Recorder, RecorderOptions, RunMeta, StepSample, entity, read_recording,
};

#[test]
fn flipped_bytes_are_reported_not_panicked_on() -> Result<(), RecordError> {
    let dir = std::env::temp_dir().join(format!("feasible-record-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok();
    let path = dir.join("full.rrd");
    let meta = RunMeta {
        scenario: "corrupt".into(),
        state_names: vec!["x1".into(), "x2".into()],
        input_names: vec!["u".into()],
        ..RunMeta::default()
    };
    let options = RecorderOptions {
        flush_every_steps: 5,
        max_flush_interval: None,
    };
    let mut rec = Recorder::create_with(&path, &meta, options)?;
    for k in 0..40u64 {
        let x = [k as f64, -(k as f64)];
        rec.log_step(&StepSample {
            k,
            t: k as f64 * 0.1,
            x: &x,
            u: &[0.5],
            phi: Some(1.0),
            mode: "local",
            ..StepSample::default()
        })?;
    }
    rec.finish()?;
    let bytes = std::fs::read(&path).map_err(|source| RecordError::Open {
        path: path.clone(),
        source,
    })?;
    let x1 = entity(&["state", "x", "x1"]);
    let full_rows = read_recording(&path)?
        .entities
        .get(&x1)
        .map_or(0, |e| e.temporal_rows);
    assert_eq!(full_rows, 40);

    std::panic::set_hook(Box::new(|_| {}));
    let (mut reported, mut refused) = (0, 0);
    let mut faults = Vec::new();
    let bad_path = dir.join("bad.rrd");
    // Flip one byte at 100 evenly spread offsets past the 12-byte stream header.
    for i in 0..100 {
        let at = 12 + (bytes.len() - 12) * i / 100;
        let mut bad = bytes.clone();
        bad[at] ^= 0x5a;
        std::fs::write(&bad_path, &bad).map_err(|source| RecordError::Create {
            path: bad_path.clone(),
            source,
        })?;
        match read_recording(&bad_path) {
            Ok(s) => {
                let rows = s.entities.get(&x1).map_or(0, |e| e.temporal_rows);
                if rows > full_rows {
                    faults.push(format!("flip at {at}: {rows} rows"));
                }
                reported += usize::from(s.decode_error.is_some());
            }
            Err(e) => {
                if !e.to_string().contains("bad.rrd") {
                    faults.push(format!("flip at {at}: {e}"));
                }
                refused += 1;
            }
        }
    }
    let _ = std::panic::take_hook();
    assert!(faults.is_empty(), "{faults:#?}");
    eprintln!("of 100 single-byte flips: {reported} reported in the summary, {refused} refused");
    assert!(reported + refused > 0, "some flips must be noticed");
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}
