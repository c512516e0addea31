//! Fuzz targets: inputs a bag or the wire may carry, each of which must
//! end in a value or an error, never a panic. The test suite runs a short
//! pass over mutations of the corpus in `nodes/bag/tests/corpus/`
//! (tests/fuzz.rs); `scripts/fuzz-long.sh` runs a long one and reports how
//! many inputs it tried.

use std::ops::ControlFlow;
use std::path::Path;

use scoop_msgs::RosMessage;

use crate::reader::TopicFilter;

/// Inputs tried on one target, printed as `fuzz-inputs <target> <n>` when
/// dropped (scripts/fuzz-long.sh adds them up).
pub struct InputCounter(&'static str, std::sync::atomic::AtomicU64);

impl InputCounter {
    pub const fn new(target: &'static str) -> Self {
        Self(target, std::sync::atomic::AtomicU64::new(0))
    }

    pub fn one(&self) {
        self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Drop for InputCounter {
    fn drop(&mut self) {
        eprintln!(
            "fuzz-inputs {} {}",
            self.0,
            self.1.load(std::sync::atomic::Ordering::Relaxed)
        );
    }
}
use crate::{cdr, mcap_storage, metadata::BagMetadata, qos, Bag};

/// `data` decoded as every message type of the suite; where it decodes,
/// encoding the value and decoding that again must give the same value.
/// Returns how many types took it.
pub fn cdr_every_type(data: &[u8]) -> usize {
    let mut took = 0;
    macro_rules! one {
        ($ty:ty) => {
            if let Ok(v) = cdr::decode::<$ty>(data) {
                took += 1;
                let again = cdr::decode::<$ty>(&cdr::encode(&v));
                assert!(
                    again.as_ref() == Ok(&v) || has_nan(&v),
                    "{}: a decoded value does not survive encoding",
                    <$ty as RosMessage>::ros_type_name()
                );
            }
        };
    }
    scoop_msgs::for_each_message_type!(one);
    took
}

/// NaN != NaN: values with one compare unequal after a faithful round trip.
fn has_nan<T: serde::Serialize>(v: &T) -> bool {
    serde_json::to_string(v).map_or(true, |s| s.contains("null"))
}

/// The bytes as an MCAP file: topics, then every message.
pub fn mcap_bytes(data: &[u8]) {
    let path = Path::new("fuzz.mcap");
    let _ = mcap_storage::topics_in(path, data);
    let _ = mcap_storage::for_each_in(path, data, &TopicFilter::All, &mut |m| {
        let _ = cdr::check_known(m.type_name, m.data);
        ControlFlow::Continue(())
    });
}

/// The bytes as a bag file at `path` (written there): opened, topics'
/// schemas checked, every message read and decoded where its type is
/// known. For sqlite3, which reads files only.
pub fn bag_file(path: &Path, data: &[u8]) {
    if std::fs::write(path, data).is_err() {
        return;
    }
    let Ok(bag) = Bag::open(path) else { return };
    for t in bag.topics() {
        let _ = bag.check_schema(&t.name);
    }
    let _ = bag.for_each(&TopicFilter::All, |m| {
        let _ = cdr::check_known(m.type_name, m.data);
        ControlFlow::Continue(())
    });
}

/// The text as metadata.yaml and as offered QoS profiles.
pub fn metadata_text(text: &str) {
    let _ = BagMetadata::parse(text);
    let _ = qos::parse_profiles(text);
}
