//! Damaged and mismatched bags: each gets an error that names the file
//! and, where it applies, the topic and the record.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use scoop_bag::qos::DEFAULT_QOS;
use scoop_bag::{cdr, Bag, BagError, BagWriter, TopicFilter};
use scoop_msgs::msg::ScoopAction;
use scoop_msgs::sensor_msgs::Image;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scoop_bag_errors_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A bag of 20 actions on /scoop/chosen_action and 20 images on /camera.
fn write_bag(dir: &Path) -> PathBuf {
    let mut w = BagWriter::create(dir).unwrap();
    let actions = w
        .add_topic(
            "/scoop/chosen_action",
            "scoop_msgs/msg/ScoopAction",
            &[DEFAULT_QOS],
        )
        .unwrap();
    let images = w
        .add_topic("/camera", "sensor_msgs/msg/Image", &[DEFAULT_QOS])
        .unwrap();
    for i in 0..20i32 {
        let action = ScoopAction {
            grid_index: i,
            x: 0.3,
            ..Default::default()
        };
        w.write(actions, 1_000 + i as u64, &cdr::encode(&action))
            .unwrap();
        let image = Image {
            width: 4,
            height: 4,
            step: 12,
            encoding: "rgb8".into(),
            data: vec![i as u8; 48],
            ..Default::default()
        };
        w.write(images, 1_000 + i as u64, &cdr::encode(&image))
            .unwrap();
    }
    let meta = w.finish().unwrap();
    dir.join(&meta.relative_file_paths[0])
}

fn read_all(bag: &Bag) -> Result<u64, BagError> {
    bag.for_each(&TopicFilter::All, |m| {
        cdr::check_known(m.type_name, m.data).unwrap();
        ControlFlow::Continue(())
    })
}

#[test]
fn a_truncated_bag_reads_up_to_the_damage_and_says_where() {
    let dir = scratch("truncated");
    let file = write_bag(&dir);
    let whole = std::fs::read(&file).unwrap();
    let cut = dir.join("cut.mcap");
    for keep in [whole.len() * 3 / 4, whole.len() / 2, 40, 9] {
        std::fs::write(&cut, &whole[..keep]).unwrap();
        let err = match Bag::open(&cut) {
            Err(e) => e,
            Ok(bag) => read_all(&bag).unwrap_err(),
        };
        let text = err.to_string();
        assert!(text.contains("cut.mcap"), "{keep} bytes: {text}");
        assert!(
            matches!(err, BagError::Corrupt { .. } | BagError::NotABag { .. }),
            "{keep} bytes: {err:?}"
        );
    }
    // Not a bag at all.
    std::fs::write(&cut, b"hello, not an MCAP file").unwrap();
    assert!(matches!(Bag::open(&cut), Err(BagError::NotABag { .. })));
    let db = dir.join("x.db3");
    std::fs::write(&db, vec![7u8; 4096]).unwrap();
    let err = Bag::open(&db).unwrap_err();
    assert!(
        matches!(err, BagError::NotABag { .. }) && err.to_string().contains("x.db3"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_message_that_is_not_its_type_is_named_by_topic_and_index() {
    let dir = scratch("mismatch");
    let mut w = BagWriter::create(&dir).unwrap();
    let t = w
        .add_topic(
            "/scoop/chosen_action",
            "scoop_msgs/msg/ScoopAction",
            &[DEFAULT_QOS],
        )
        .unwrap();
    w.write(t, 1, &cdr::encode(&ScoopAction::default()))
        .unwrap();
    w.write(t, 2, &[0, 1, 0, 0, 5]).unwrap();
    w.finish().unwrap();
    let bag = Bag::open(&dir).unwrap();
    let mut bad = vec![];
    bag.for_each(&TopicFilter::All, |m| {
        if let Err(e) = cdr::decode::<ScoopAction>(m.data) {
            bad.push((m.topic.to_string(), m.index, e.to_string()));
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(bad.len(), 1);
    assert_eq!((bad[0].0.as_str(), bad[0].1), ("/scoop/chosen_action", 1));
    assert!(
        bad[0].2.contains("scoop_msgs/msg/ScoopAction"),
        "{}",
        bad[0].2
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_types_missing_topics_and_other_definitions_are_refused_by_name() {
    let dir = scratch("schemas");
    let mut w = BagWriter::create(&dir).unwrap();
    w.add_topic_with_definition(
        "/odd",
        "odd_msgs/msg/Thing",
        "int32 a\n",
        None,
        &[DEFAULT_QOS],
    )
    .unwrap();
    // An Image recorded with another definition of the type.
    w.add_topic_with_definition(
        "/old_image",
        "sensor_msgs/msg/Image",
        "uint32 height\nuint32 width\n",
        Some("RIHS01_00"),
        &[],
    )
    .unwrap();
    w.add_topic_with_definition(
        "/unhashed_image",
        "sensor_msgs/msg/Image",
        "uint32 height\nuint32 width\n",
        None,
        &[],
    )
    .unwrap();
    let ok = w.add_topic("/image", "sensor_msgs/msg/Image", &[]).unwrap();
    w.write(ok, 1, &cdr::encode(&Image::default())).unwrap();
    assert!(w
        .add_topic("/x", "no_such/msg/Type", &[])
        .unwrap_err()
        .to_string()
        .contains("no_such/msg/Type"));
    w.finish().unwrap();
    let bag = Bag::open(&dir).unwrap();
    let err = bag.check_schema("/odd").unwrap_err().to_string();
    assert!(
        err.contains("/odd")
            && err.contains("odd_msgs/msg/Thing")
            && err.contains("metadata.yaml") == false,
        "{err}"
    );
    let err = bag.check_schema("/old_image").unwrap_err().to_string();
    assert!(
        err.contains("/old_image") && err.contains("type hash RIHS01_00"),
        "{err}"
    );
    let err = bag.check_schema("/unhashed_image").unwrap_err().to_string();
    assert!(
        err.contains("/unhashed_image") && err.contains("other fields"),
        "{err}"
    );
    bag.check_schema("/image").unwrap();
    let err = bag
        .require_topics(&["/image", "/nope", "/also_not"])
        .unwrap_err();
    match &err {
        BagError::MissingTopics {
            missing, available, ..
        } => {
            assert_eq!(missing, &["/nope".to_string(), "/also_not".to_string()]);
            assert!(available.contains(&"/image".to_string()));
        }
        e => panic!("{e:?}"),
    }
    assert!(err.to_string().contains(dir.to_str().unwrap()));
    // A broken metadata.yaml is named.
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information: {version: 9}",
    )
    .unwrap();
    let err = Bag::open(&dir).unwrap_err().to_string();
    assert!(
        err.contains("metadata.yaml") && err.contains("relative_file_paths"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
