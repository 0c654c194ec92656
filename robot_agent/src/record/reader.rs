//! Reading an MCAP file's messages, bounded: no record or decompressed chunk
//! over [`MAX_RECORD_BYTES`] is read.

use std::collections::BTreeMap;

use anyhow::{anyhow, bail};

/// Longest record (or decompressed chunk) a recording may hold: a camera image
/// of 640x480 in JSON is about 0.8 MiB.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// Calls `each(topic, data)` for every message of an MCAP file, in file order.
/// A record or chunk longer than [`MAX_RECORD_BYTES`] (as a hostile file may
/// declare) is an error, not an allocation.
pub fn for_each_message(
    bytes: &[u8],
    mut each: impl FnMut(&str, &[u8]) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_prevalidate_chunk_crcs(true),
    );
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut pos = 0usize;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| anyhow!("not a valid MCAP file: {e}"))? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(bytes.len() - pos);
                if n == 0 {
                    bail!("the MCAP file ends too early (truncated?)");
                }
                reader.insert(n).copy_from_slice(&bytes[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(|e| anyhow!("a bad MCAP record: {e}"))? {
                    mcap::records::Record::Channel(c) => {
                        topics.insert(c.id, c.topic);
                    }
                    mcap::records::Record::Message { header, data } => {
                        let topic = topics.get(&header.channel_id).ok_or_else(|| {
                            anyhow!("a message on channel {} never declared", header.channel_id)
                        })?;
                        each(topic, &data)?;
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}
