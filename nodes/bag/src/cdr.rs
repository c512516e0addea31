//! A serialized message as DDS carries it and rosbag2 stores it: a 4-byte
//! encapsulation header (plain CDR, little or big endian) and the CDR
//! body, decoded into the suite's types with the same serde definitions
//! the nodes use over DDS.

use byteorder::{BigEndian, LittleEndian};
use scoop_msgs::RosMessage;

/// Little-endian plain CDR (XCDR1), what every ROS 2 publisher here writes.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const CDR_BE: [u8; 2] = [0x00, 0x00];

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CdrError {
    #[error("{0} bytes: shorter than the 4-byte encapsulation header")]
    TooShort(usize),
    #[error("encapsulation {0:02x}{1:02x}: not plain CDR (big or little endian)")]
    Encapsulation(u8, u8),
    #[error("not a {type_name}: {reason}")]
    Body { type_name: String, reason: String },
}

/// `data` as a `T`.
pub fn decode<T: RosMessage>(data: &[u8]) -> Result<T, CdrError> {
    if data.len() < 4 {
        return Err(CdrError::TooShort(data.len()));
    }
    let body = &data[4..];
    let decoded = match [data[0], data[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        h if h == CDR_BE => cdr_encoding::from_bytes::<T, BigEndian>(body),
        [a, b] => return Err(CdrError::Encapsulation(a, b)),
    };
    decoded.map(|(msg, _)| msg).map_err(|e| CdrError::Body {
        type_name: T::ros_type_name(),
        reason: e.to_string(),
    })
}

/// `msg` as little-endian CDR with its header.
pub fn encode<T: RosMessage>(msg: &T) -> Vec<u8> {
    let mut out = CDR_LE.to_vec();
    // Serializing the suite's own serde types to a Vec cannot fail: no
    // maps, no unsized sequences of unknown length.
    out.extend(
        cdr_encoding::to_vec::<T, LittleEndian>(msg).expect("the suite's types serialize to CDR"),
    );
    out
}

/// Whether `data` decodes as the type named `type_name`, for every type
/// the suite knows: `Ok(None)` for a type it does not.
pub fn check_known(type_name: &str, data: &[u8]) -> Result<Option<()>, CdrError> {
    macro_rules! try_type {
        ($ty:ty) => {
            if <$ty as RosMessage>::ros_type_name() == type_name {
                return decode::<$ty>(data).map(|_| Some(()));
            }
        };
    }
    scoop_msgs::for_each_message_type!(try_type);
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_msgs::sensor_msgs::Image;

    #[test]
    fn round_trip_and_bad_headers() {
        let img = Image {
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            step: 9,
            data: (0..18).collect(),
            ..Default::default()
        };
        let data = encode(&img);
        assert_eq!(&data[..4], &CDR_LE);
        assert_eq!(decode::<Image>(&data).unwrap(), img);
        assert_eq!(decode::<Image>(&data[..3]), Err(CdrError::TooShort(3)));
        let mut bad = data.clone();
        bad[1] = 0x07;
        assert_eq!(decode::<Image>(&bad), Err(CdrError::Encapsulation(0, 7)));
        let cut = decode::<Image>(&data[..data.len() - 5]).unwrap_err();
        assert!(cut.to_string().contains("sensor_msgs/msg/Image"), "{cut}");
        assert_eq!(check_known("sensor_msgs/msg/Image", &data), Ok(Some(())));
        assert_eq!(check_known("foo_msgs/msg/Bar", &data), Ok(None));
    }
}
