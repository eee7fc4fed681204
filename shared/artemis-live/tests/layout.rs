//! The shipped Foxglove layout shows the robot live: a URDF layer reads the parameter the
//! bridge serves and is placed by `/tf`, the topic the bridge publishes.

#[test]
fn the_layout_has_a_live_urdf_layer_on_the_bridges_parameter() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/foxglove-layout.json"
    );
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let panel = &layout["configById"]["3D!artemis"];
    let live: Vec<&serde_json::Value> = panel["layers"]
        .as_object()
        .unwrap()
        .values()
        .filter(|l| l["layerId"] == "foxglove.Urdf" && l["sourceType"] == "param")
        .collect();
    assert_eq!(live.len(), 1);
    assert_eq!(live[0]["parameter"], artemis_live::ROBOT_DESCRIPTION_PARAM);
    assert_eq!(live[0]["controlMode"], "transforms");
    assert_eq!(panel["topics"][artemis_log::TF_TOPIC]["visible"], true);
}
