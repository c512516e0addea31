//! Checks of what the Foxglove view shows (scoop_view), seen live by
//! tests/peers/foxglove_peer.py or read from its MCAP file.

use scoop_view::channels;
use serde_json::Value;

/// (topic, schema name) of each channel in a list foxglove_peer.py
/// printed, sorted; every one protobuf with a protobuf schema.
pub fn topics_and_schemas(list: &Value) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = list
        .as_array()
        .expect("a channel list")
        .iter()
        .map(|c| {
            assert_eq!(c["encoding"], "protobuf", "{c}");
            assert_eq!(c["schemaEncoding"], "protobuf", "{c}");
            (
                c["topic"].as_str().unwrap().to_string(),
                c["schemaName"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    v.sort();
    v
}

/// The channels the view declares, sorted.
pub fn expected_channels() -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = channels::ALL
        .iter()
        .map(|(t, s)| (t.to_string(), s.to_string()))
        .collect();
    v.sort();
    v
}

/// What a view of an episode of `attempts` attempts on the 640x480
/// camera must show on each channel (seen live or read from its file).
pub fn check_view(seen: &Value, attempts: u64) {
    let received = &seen["received"];
    for (topic, _) in channels::ALL {
        assert!(
            received[topic].as_u64().unwrap_or(0) >= 1,
            "nothing on {topic}: {received}"
        );
    }
    assert_eq!(received[channels::ATTEMPTS], attempts, "{received}");
    let first = &seen["first"];
    let colour = &first[channels::OBSERVATION_COLOR];
    assert_eq!(
        (&colour["width"], &colour["height"], &colour["encoding"]),
        (&Value::from(640), &Value::from(480), &Value::from("rgb8")),
        "{colour}"
    );
    assert_eq!(colour["bytes"], 640 * 480 * 3);
    assert_eq!(colour["frame_id"], "camera_color_optical_frame");
    let depth = &first[channels::OBSERVATION_DEPTH];
    assert_eq!(
        (&depth["encoding"], &depth["bytes"]),
        (&Value::from("32FC1"), &Value::from(640 * 480 * 4))
    );
    let tray = &first[channels::TRAY_COLOR];
    assert_eq!(tray["frame_id"], "tray");
    let terrain = &first[channels::TERRAIN];
    assert_eq!(
        terrain["fields"],
        serde_json::json!(["red", "green", "blue", "alpha", "elevation"])
    );
    assert_eq!(
        terrain["column_count"], tray["width"],
        "one grid cell per map cell"
    );
    let scene = first[channels::SCENE]["entities"].as_array().unwrap();
    let chosen = scene
        .iter()
        .find(|e| e["id"] == "chosen_scoop")
        .unwrap_or_else(|| panic!("the chosen scoop in the scene: {scene:?}"));
    assert_eq!(
        (&chosen["frame_id"], &chosen["arrows"]),
        (&Value::from("tray"), &Value::from(1))
    );
    assert!(
        chosen["lines"][0].as_u64().unwrap() > 10,
        "its tool path: {chosen}"
    );
    let sample = &first[channels::ATTEMPTS];
    assert_eq!(sample["attempt"], 1, "{sample}");
    assert!(
        sample["measured_cm3"].as_f64().unwrap().is_finite(),
        "{sample}"
    );
    assert!(
        sample["predicted_std_cm3"].as_f64().unwrap() > 0.0,
        "kCMD's std: {sample}"
    );
    let tip = &first[channels::TIP_POSE];
    assert_eq!(tip["frame_id"], "tray", "{tip}");
}
