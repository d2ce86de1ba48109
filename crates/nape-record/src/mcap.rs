//! The MCAP recorder: Foxglove JSON channels and nape's raw channels, zstd-compressed
//! chunks, written to `.<name>.partial` and renamed into place by [`McapRecorder::finish`].
//!
//! Raw channels have no schema (schema id 0) and the message encoding `nape.f64le`: each
//! message is the array's values as little-endian IEEE-754 doubles, row after row, with no
//! header; the channel metadata says what a row is (`layout`, e.g. `f64le[N][3]`, `rows`,
//! `units`, `description`), so that any MCAP reader plus `numpy.frombuffer(data, "<f8")`
//! decodes it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::RecordError;
use crate::atomic::temp_path;
use crate::foxglove::{self, nanos};

/// The message encoding of nape's raw channels.
pub const RAW_ENCODING: &str = "nape.f64le";

/// What a raw channel's rows are.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLayout {
    /// Rows per message.
    pub rows: usize,
    /// Values per row (3 for positions).
    pub columns: usize,
    /// Units of the values (`m`, `N`, `J`).
    pub units: String,
    /// What the rows are.
    pub description: String,
}

/// An MCAP file being written.
pub struct McapRecorder {
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<::mcap::Writer<BufWriter<File>>>,
    raw: BTreeMap<u16, RawLayout>,
    sequence: u32,
    messages: u64,
}

impl McapRecorder {
    /// Starts `path` (written as `.<name>.partial` until [`finish`](Self::finish)).
    pub fn create(path: &Path) -> Result<McapRecorder, RecordError> {
        let tmp = temp_path(path);
        let file = File::create(&tmp).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let options = ::mcap::WriteOptions::new()
            .compression(Some(::mcap::Compression::Zstd))
            .profile("")
            .library(concat!("nape-record ", env!("CARGO_PKG_VERSION")));
        let writer = options
            .create(BufWriter::new(file))
            .map_err(|source| RecordError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(McapRecorder {
            path: path.to_path_buf(),
            tmp,
            writer: Some(writer),
            raw: BTreeMap::new(),
            sequence: 0,
            messages: 0,
        })
    }

    fn err(&self, source: ::mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn writer(&mut self) -> Result<&mut ::mcap::Writer<BufWriter<File>>, RecordError> {
        self.writer
            .as_mut()
            .ok_or_else(|| RecordError::Shape("the MCAP file is already closed".into()))
    }

    /// A JSON channel with a JSON Schema (`jsonschema` schema encoding).
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, RecordError> {
        let w = self.writer()?;
        let r = w
            .add_schema(schema_name, "jsonschema", schema.as_bytes())
            .and_then(|id| w.add_channel(id, topic, "json", metadata));
        r.map_err(|e| self.err(e))
    }

    /// A `foxglove.FrameTransforms` channel.
    pub fn add_frame_transforms(&mut self, topic: &str) -> Result<u16, RecordError> {
        self.add_json_channel(
            topic,
            "foxglove.FrameTransforms",
            foxglove::FRAME_TRANSFORMS_SCHEMA,
            &BTreeMap::new(),
        )
    }

    /// A `foxglove.SceneUpdate` channel.
    pub fn add_scene_update(&mut self, topic: &str) -> Result<u16, RecordError> {
        self.add_json_channel(
            topic,
            "foxglove.SceneUpdate",
            foxglove::SCENE_UPDATE_SCHEMA,
            &BTreeMap::new(),
        )
    }

    /// A raw `nape.f64le` channel with `layout`.
    pub fn add_raw_channel(&mut self, topic: &str, layout: RawLayout) -> Result<u16, RecordError> {
        let metadata = BTreeMap::from([
            (
                "layout".to_string(),
                format!("f64le[{}][{}]", layout.rows, layout.columns),
            ),
            ("rows".to_string(), layout.rows.to_string()),
            ("columns".to_string(), layout.columns.to_string()),
            ("units".to_string(), layout.units.clone()),
            ("description".to_string(), layout.description.clone()),
        ]);
        let w = self.writer()?;
        let id = w
            .add_channel(0, topic, RAW_ENCODING, &metadata)
            .map_err(|e| self.err(e))?;
        self.raw.insert(id, layout);
        Ok(id)
    }

    fn write_bytes(&mut self, channel: u16, time: f64, data: &[u8]) -> Result<(), RecordError> {
        let header = ::mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: nanos(time),
            publish_time: nanos(time),
        };
        self.sequence = self.sequence.wrapping_add(1);
        let w = self.writer()?;
        let r = w.write_to_known_channel(&header, data);
        r.map_err(|e| self.err(e))?;
        self.messages += 1;
        Ok(())
    }

    /// Writes `message` as JSON on a JSON channel at simulated time `time` (s).
    pub fn write_json<T: Serialize>(
        &mut self,
        channel: u16,
        time: f64,
        message: &T,
    ) -> Result<(), RecordError> {
        let data = serde_json::to_vec(message)?;
        self.write_bytes(channel, time, &data)
    }

    /// Writes rows of values on a raw channel; the row count and width must match its layout.
    pub fn write_raw<const N: usize>(
        &mut self,
        channel: u16,
        time: f64,
        rows: &[[f64; N]],
    ) -> Result<(), RecordError> {
        let layout = self
            .raw
            .get(&channel)
            .ok_or_else(|| RecordError::Shape(format!("channel {channel} is not a raw channel")))?;
        if layout.rows != rows.len() || layout.columns != N {
            return Err(RecordError::Shape(format!(
                "raw channel {channel}: {} rows of {N} given, the layout is {} rows of {}",
                rows.len(),
                layout.rows,
                layout.columns
            )));
        }
        let data: Vec<u8> = rows
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        self.write_bytes(channel, time, &data)
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and footer, and renames the file into place. Returns the number of
    /// messages.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.close()
    }

    fn close(&mut self) -> Result<u64, RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(self.messages);
        };
        w.finish().map_err(|e| self.err(e))?;
        let mut buf = w.into_inner();
        use std::io::Write as _;
        let io = |source| RecordError::Io {
            path: self.path.clone(),
            source,
        };
        buf.flush().map_err(io)?;
        drop(buf);
        std::fs::rename(&self.tmp, &self.path).map_err(io)?;
        Ok(self.messages)
    }
}

impl Drop for McapRecorder {
    /// A recorder dropped without [`finish`](McapRecorder::finish) (an error path) still
    /// closes its file properly, so that what was recorded stays readable.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_readable_file_only_when_closed() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("t.mcap");
        let mut r = McapRecorder::create(&path).expect("create");
        let tf = r.add_frame_transforms("/tf").expect("channel");
        let raw = r
            .add_raw_channel(
                "/raw",
                RawLayout {
                    rows: 2,
                    columns: 3,
                    units: "m".into(),
                    description: "test".into(),
                },
            )
            .expect("raw");
        r.write_json(tf, 0.5, &foxglove::FrameTransforms::default())
            .expect("json");
        r.write_raw(raw, 0.5, &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
            .expect("raw");
        assert!(r.write_raw(raw, 0.5, &[[1.0, 2.0, 3.0]]).is_err());
        assert!(!path.exists(), "renamed before it is closed");
        assert_eq!(r.finish().expect("finish"), 2);
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
        assert_eq!(&bytes[bytes.len() - 8..], b"\x89MCAP0\r\n");
        let summary = ::mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        let stats = summary.stats.expect("statistics");
        assert_eq!(stats.message_count, 2);
        assert_eq!(stats.channel_count, 2);
        let msgs: Vec<_> = ::mcap::MessageStream::new(&bytes)
            .expect("stream")
            .collect::<Result<_, _>>()
            .expect("messages");
        assert_eq!(msgs[1].data.len(), 48);
        assert_eq!(msgs[0].log_time, 500_000_000);
    }

    #[test]
    fn a_dropped_recorder_still_closes_its_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("t.mcap");
        {
            let mut r = McapRecorder::create(&path).expect("create");
            let tf = r.add_frame_transforms("/tf").expect("channel");
            r.write_json(tf, 0.0, &foxglove::FrameTransforms::default())
                .expect("json");
        }
        let bytes = std::fs::read(&path).expect("read");
        let n = ::mcap::MessageStream::new(&bytes).expect("stream").count();
        assert_eq!(n, 1);
    }
}
