//! Where each keypoint sits on the H1 model: a body and a point in that body's frame. The
//! retargeter, the round-trip test and the AMP features all read keypoints through here.
use crate::keypoints::Keypoint;
use drdp_sim::model::H1Layout;
use mujoco_rs::prelude::*;

/// The hand point: centre of the sphere at the end of each elbow link (Menagerie h1.xml).
pub const HAND_OFFSET: [f64; 3] = [0.28, 0.0, -0.015];

/// (body id, point in body frame) of a keypoint on H1.
pub fn keypoint_site(model: &MjModel, layout: &H1Layout, k: Keypoint) -> (usize, [f64; 3]) {
    let body = |name: &str| {
        model
            .name_to_id(MjtObjBase::mjOBJ_BODY, name)
            .expect("H1 body")
    };
    match k {
        Keypoint::Pelvis => (layout.pelvis_body, [0.0; 3]),
        Keypoint::LeftFoot => (layout.left_foot_body, [0.0; 3]),
        Keypoint::RightFoot => (layout.right_foot_body, [0.0; 3]),
        Keypoint::LeftHand => (layout.left_hand_body, HAND_OFFSET),
        Keypoint::RightHand => (layout.right_hand_body, HAND_OFFSET),
        Keypoint::LeftKnee => (body("left_knee_link"), [0.0; 3]),
        Keypoint::RightKnee => (body("right_knee_link"), [0.0; 3]),
        Keypoint::LeftElbow => (layout.left_hand_body, [0.0; 3]),
        Keypoint::RightElbow => (layout.right_hand_body, [0.0; 3]),
    }
}

/// World position of a body-frame point (after kinematics).
pub fn world_point<M: mujoco_rs::wrappers::mj_model::traits::ModelType>(
    data: &MjData<M>,
    body: usize,
    local: &[f64; 3],
) -> [f64; 3] {
    let p = data.xpos()[body];
    let r = data.xmat()[body];
    [
        p[0] + r[0] * local[0] + r[1] * local[1] + r[2] * local[2],
        p[1] + r[3] * local[0] + r[4] * local[1] + r[5] * local[2],
        p[2] + r[6] * local[0] + r[7] * local[1] + r[8] * local[2],
    ]
}
