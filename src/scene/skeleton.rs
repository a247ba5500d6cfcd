//! The working joint layout (Human3.6M's 17 joints) and how other layouts map onto it.
//!
//! | # | joint | from OpenPose BODY_25B | from HALPE_26, _68, _136 | from COCO-17, COCO-133 | from OpenPose BODY_25 | from BlazePose | from a Pose2Sim TRC |
//! |---|-------|------------------------|--------------------------|------------------------|-----------------------|----------------|---------------------|
//! | 0 | pelvis | mean(LHip 11, RHip 12) | mean(11, 12) | mean(11, 12) | mean(RHip 9, LHip 12) | mean(left_hip 23, right_hip 24) | mean(LHip, RHip) |
//! | 1–3 | r_hip, r_knee, r_ankle | 12, 14, 16 | 12, 14, 16 | 12, 14, 16 | 9, 10, 11 | 24, 26, 28 | RHip, RKnee, RAnkle |
//! | 4–6 | l_hip, l_knee, l_ankle | 11, 13, 15 | 11, 13, 15 | 11, 13, 15 | 12, 13, 14 | 23, 25, 27 | LHip, LKnee, LAnkle |
//! | 7 | spine | mean(shoulders, hips) | mean(5, 6, 11, 12) | mean(5, 6, 11, 12) | mean(2, 5, 9, 12) | mean(11, 12, 23, 24) | mean(shoulders, hips) |
//! | 8 | thorax | mean(LShoulder 5, RShoulder 6) | mean(5, 6) | mean(5, 6) | mean(RShoulder 2, LShoulder 5) | mean(left_shoulder 11, right_shoulder 12) | mean(LShoulder, RShoulder) |
//! | 9 | neck_nose | Nose 0 | 0 | 0 | 0 | 0 | Nose |
//! | 10 | head | HeadTop 18 | Head 17 | mean(LEar 3, REar 4) | mean(REar 17, LEar 18) | mean(left_ear 7, right_ear 8) | Head |
//! | 11–13 | l_shoulder, l_elbow, l_wrist | 5, 7, 9 | 5, 7, 9 | 5, 7, 9 | 5, 6, 7 | 11, 13, 15 | LShoulder, LElbow, LWrist |
//! | 14–16 | r_shoulder, r_elbow, r_wrist | 6, 8, 10 | 6, 8, 10 | 6, 8, 10 | 2, 3, 4 | 12, 14, 16 | RShoulder, RElbow, RWrist |
//!
//! BODY_25B's first 17 keypoints are COCO's; it adds UpperNeck (17), HeadTop (18) and six foot
//! points (19–24), which are not used. BODY_25, OpenPose's default model, orders them
//! otherwise (Neck 1 and MidHip 8, which are not used, the eyes and ears at 15–18) but puts the
//! same six foot points at 19–24. HALPE_26 (RTMPose's and AlphaPose's body-with-feet model,
//! what Pose2Sim and Sports2D run by default, `pose_model = 'Body_with_feet'`) and COCO-133
//! (their whole-body model) also begin with COCO's 17; HALPE_26 adds Head (a head top, 17),
//! Neck (18), Hip (19) and six foot points (20–25), COCO-133 six foot points, the face and the
//! hands, none of which are used; AlphaPose's HALPE_68 and HALPE_136 are HALPE_26 followed by
//! the hands (68) or the face and the hands (136). BlazePose (MediaPipe's 33 pose landmarks, what FreeMoCap
//! detects and Pose2Sim reads) has its own order: the face at 0–10, the arms from 11, the hands'
//! fingers at 17–22, the legs from 23, the heels and foot tips at 29–32.
//!
//! # Pitfalls
//! - A derived joint (pelvis, spine, thorax) is the mean of its sources in the image; that is
//!   the projection of the 3D mean only up to perspective, a sub-pixel effect at body scale.
//!   It exists only where all its sources were detected, with the smallest of their
//!   confidences.
//! - BODY_25 and BODY_25B both have 25 keypoints, so a file cannot say which it holds, and
//!   either read as the other gives a skeleton of eyes and hips for ankles. The dataset
//!   decides from the subject's detections ([`LayoutVotes`]): each layout's ankles against
//!   the heels both put at 21 and 24, or, where the heels are missing, which layout's ankles
//!   lie lower in the image.

use serde::{Deserialize, Serialize};

pub const JOINT_COUNT: usize = 17;

pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "pelvis",
    "r_hip",
    "r_knee",
    "r_ankle",
    "l_hip",
    "l_knee",
    "l_ankle",
    "spine",
    "thorax",
    "neck_nose",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
];

pub const BONES: [(usize, usize); 16] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (0, 4),
    (4, 5),
    (5, 6),
    (0, 7),
    (7, 8),
    (8, 9),
    (9, 10),
    (8, 11),
    (11, 12),
    (12, 13),
    (8, 14),
    (14, 15),
    (15, 16),
];

/// Joint pairs that trade places under a left/right swap.
pub const LEFT_RIGHT_PAIRS: [(usize, usize); 6] = [(1, 4), (2, 5), (3, 6), (11, 14), (12, 15), (13, 16)];

/// A 2D keypoint layout a detector writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SourceLayout {
    Body25b,
    Body25,
    Halpe26,
    /// AlphaPose's HALPE_68 and HALPE_136: HALPE_26's 26, then the hands (and the face).
    Halpe68,
    Halpe136,
    Coco17,
    Coco133,
    BlazePose,
}

impl SourceLayout {
    /// Every layout, in the order menus list them.
    pub const ALL: [Self; 8] = [
        Self::Body25,
        Self::Body25b,
        Self::Halpe26,
        Self::Halpe68,
        Self::Halpe136,
        Self::Coco17,
        Self::Coco133,
        Self::BlazePose,
    ];

    /// The layout a file's keypoint count implies: 25 reads as BODY_25B until the dataset's
    /// detections say BODY_25 ([`LayoutVotes`]).
    pub fn from_keypoint_count(count: usize) -> Option<Self> {
        match count {
            25 => Some(Self::Body25b),
            26 => Some(Self::Halpe26),
            68 => Some(Self::Halpe68),
            136 => Some(Self::Halpe136),
            17 => Some(Self::Coco17),
            133 => Some(Self::Coco133),
            33 => Some(Self::BlazePose),
            _ => None,
        }
    }

    pub fn keypoint_count(self) -> usize {
        match self {
            Self::Body25b | Self::Body25 => 25,
            Self::Halpe26 => 26,
            Self::Halpe68 => 68,
            Self::Halpe136 => 136,
            Self::Coco17 => 17,
            Self::Coco133 => 133,
            Self::BlazePose => 33,
        }
    }

    /// Whether its head joint is the ears' mean (BODY_25, COCO-17, COCO-133, BlazePose) rather
    /// than a head top (BODY_25B, HALPE_26, HALPE_68, HALPE_136).
    pub fn head_is_ears(self) -> bool {
        !matches!(self, Self::Body25b | Self::Halpe26 | Self::Halpe68 | Self::Halpe136)
    }

    /// Its name as a user knows it.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Body25b => "OpenPose BODY_25B",
            Self::Body25 => "OpenPose BODY_25",
            Self::Halpe26 => "HALPE_26",
            Self::Halpe68 => "HALPE_68",
            Self::Halpe136 => "HALPE_136",
            Self::Coco17 => "COCO-17",
            Self::Coco133 => "COCO-133",
            Self::BlazePose => "BlazePose",
        }
    }

    /// For each of the 17 joints, the source keypoints it is the mean of.
    pub fn sources(self) -> [&'static [usize]; JOINT_COUNT] {
        match self {
            Self::Body25 => [
                &[9, 12],
                &[9],
                &[10],
                &[11],
                &[12],
                &[13],
                &[14],
                &[2, 5, 9, 12],
                &[2, 5],
                &[0],
                &[17, 18],
                &[5],
                &[6],
                &[7],
                &[2],
                &[3],
                &[4],
            ],
            Self::BlazePose => [
                &[23, 24],
                &[24],
                &[26],
                &[28],
                &[23],
                &[25],
                &[27],
                &[11, 12, 23, 24],
                &[11, 12],
                &[0],
                &[7, 8],
                &[11],
                &[13],
                &[15],
                &[12],
                &[14],
                &[16],
            ],
            // COCO's first 17, and a head top where the layout has one.
            Self::Body25b | Self::Halpe26 | Self::Halpe68 | Self::Halpe136 | Self::Coco17 | Self::Coco133 => {
                let head: &'static [usize] = match self {
                    Self::Body25b => &[18],
                    Self::Halpe26 | Self::Halpe68 | Self::Halpe136 => &[17],
                    _ => &[3, 4],
                };
                [
                    &[11, 12],
                    &[12],
                    &[14],
                    &[16],
                    &[11],
                    &[13],
                    &[15],
                    &[5, 6, 11, 12],
                    &[5, 6],
                    &[0],
                    head,
                    &[5],
                    &[7],
                    &[9],
                    &[6],
                    &[8],
                    &[10],
                ]
            }
        }
    }
}

/// Detections that speak for BODY_25 or for BODY_25B (see the module's Pitfalls).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LayoutVotes {
    pub body25: usize,
    pub body25b: usize,
}

/// Right and left: (BODY_25's ankle, BODY_25B's ankle, the heel both layouts share).
const ANKLES_AND_HEELS: [(usize, usize, usize); 2] = [(11, 16, 24), (14, 15, 21)];

impl LayoutVotes {
    /// Adds one detection's votes: per side, the layout whose ankle is nearer that side's
    /// heel; with no heel seen, one vote for the layout whose ankles lie lower in the image
    /// (larger y). A detection with neither casts none.
    pub fn add(&mut self, keypoints: &[[f64; 3]]) {
        if keypoints.len() != 25 {
            return;
        }
        let seen = |i: usize| keypoints[i][2] > 0.0;
        let distance =
            |a: usize, b: usize| (keypoints[a][0] - keypoints[b][0]).hypot(keypoints[a][1] - keypoints[b][1]);
        let mut voted = false;
        for (body25, body25b, heel) in ANKLES_AND_HEELS {
            if seen(body25) && seen(body25b) && seen(heel) {
                voted = true;
                if distance(body25, heel) < distance(body25b, heel) {
                    self.body25 += 1;
                } else {
                    self.body25b += 1;
                }
            }
        }
        if voted {
            return;
        }
        let mean_y = |a: usize, b: usize| (seen(a) && seen(b)).then(|| 0.5 * (keypoints[a][1] + keypoints[b][1]));
        let [(right25, right25b, _), (left25, left25b, _)] = ANKLES_AND_HEELS;
        if let (Some(y25), Some(y25b)) = (mean_y(right25, left25), mean_y(right25b, left25b)) {
            if y25 > y25b {
                self.body25 += 1;
            } else {
                self.body25b += 1;
            }
        }
    }

    /// The layout at least four votes in five name, from at least five votes; `None` when the
    /// votes do not decide.
    pub fn decided(&self) -> Option<SourceLayout> {
        let total = self.body25 + self.body25b;
        if total < 5 {
            None
        } else if 5 * self.body25 >= 4 * total {
            Some(SourceLayout::Body25)
        } else if 5 * self.body25b >= 4 * total {
            Some(SourceLayout::Body25b)
        } else {
            None
        }
    }
}

/// For each of the 17 joints, the TRC marker names it is the mean of (Pose2Sim's names).
pub const TRC_SOURCES: [&[&str]; JOINT_COUNT] = [
    &["LHip", "RHip"],
    &["RHip"],
    &["RKnee"],
    &["RAnkle"],
    &["LHip"],
    &["LKnee"],
    &["LAnkle"],
    &["LShoulder", "RShoulder", "LHip", "RHip"],
    &["LShoulder", "RShoulder"],
    &["Nose"],
    &["Head"],
    &["LShoulder"],
    &["LElbow"],
    &["LWrist"],
    &["RShoulder"],
    &["RElbow"],
    &["RWrist"],
];

/// Maps one source keypoint list `(x, y, confidence)` to the 17 joints: mean position,
/// minimum confidence, `None` unless every source has confidence > 0.
pub fn map_keypoints(layout: SourceLayout, keypoints: &[[f64; 3]]) -> [Option<[f64; 3]>; JOINT_COUNT] {
    let sources = layout.sources();
    std::array::from_fn(|j| {
        let mut sum = [0.0, 0.0];
        let mut confidence = f64::INFINITY;
        for &s in sources[j] {
            let k = keypoints.get(s)?;
            if k[2].is_nan() || k[2] <= 0.0 {
                return None;
            }
            sum[0] += k[0];
            sum[1] += k[1];
            confidence = confidence.min(k[2]);
        }
        let n = sources[j].len() as f64;
        Some([sum[0] / n, sum[1] / n, confidence])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A person standing upright (image y down), by keypoint name.
    fn standing(name: &str) -> [f64; 3] {
        let (x, y) = match name {
            "nose" => (0.0, 10.0),
            "l_eye" => (3.0, 8.0),
            "r_eye" => (-3.0, 8.0),
            "l_ear" => (6.0, 9.0),
            "r_ear" => (-6.0, 9.0),
            "neck" => (0.0, 28.0),
            "upper_neck" => (0.0, 20.0),
            "head_top" => (0.0, 0.0),
            "l_shoulder" => (15.0, 30.0),
            "r_shoulder" => (-15.0, 30.0),
            "l_elbow" => (18.0, 55.0),
            "r_elbow" => (-18.0, 55.0),
            "l_wrist" => (20.0, 80.0),
            "r_wrist" => (-20.0, 80.0),
            "mid_hip" => (0.0, 90.0),
            "l_hip" => (10.0, 90.0),
            "r_hip" => (-10.0, 90.0),
            "l_knee" => (10.0, 130.0),
            "r_knee" => (-10.0, 130.0),
            "l_ankle" => (10.0, 170.0),
            "r_ankle" => (-10.0, 170.0),
            "l_big_toe" => (14.0, 178.0),
            "l_small_toe" => (16.0, 176.0),
            "l_heel" => (9.0, 175.0),
            "r_big_toe" => (-14.0, 178.0),
            "r_small_toe" => (-16.0, 176.0),
            "r_heel" => (-9.0, 175.0),
            other => panic!("no keypoint {other}"),
        };
        [x, y, 0.9]
    }

    const FEET: [&str; 6] = [
        "l_big_toe",
        "l_small_toe",
        "l_heel",
        "r_big_toe",
        "r_small_toe",
        "r_heel",
    ];
    const BODY_25B: [&str; 19] = [
        "nose",
        "l_eye",
        "r_eye",
        "l_ear",
        "r_ear",
        "l_shoulder",
        "r_shoulder",
        "l_elbow",
        "r_elbow",
        "l_wrist",
        "r_wrist",
        "l_hip",
        "r_hip",
        "l_knee",
        "r_knee",
        "l_ankle",
        "r_ankle",
        "upper_neck",
        "head_top",
    ];
    const BODY_25: [&str; 19] = [
        "nose",
        "neck",
        "r_shoulder",
        "r_elbow",
        "r_wrist",
        "l_shoulder",
        "l_elbow",
        "l_wrist",
        "mid_hip",
        "r_hip",
        "r_knee",
        "r_ankle",
        "l_hip",
        "l_knee",
        "l_ankle",
        "r_eye",
        "l_eye",
        "r_ear",
        "l_ear",
    ];

    fn person(body: &[&str; 19], heels: bool) -> Vec<[f64; 3]> {
        body.iter()
            .chain(&FEET)
            .map(|n| {
                if heels || !n.ends_with("heel") {
                    standing(n)
                } else {
                    [0.0; 3]
                }
            })
            .collect()
    }

    #[test]
    fn votes_tell_body_25_from_body_25b_by_the_ankles() {
        let votes = |k: &[[f64; 3]]| {
            let mut v = LayoutVotes::default();
            v.add(k);
            (v.body25, v.body25b)
        };
        // By the heels, one vote per side.
        assert_eq!(votes(&person(&BODY_25B, true)), (0, 2));
        assert_eq!(votes(&person(&BODY_25, true)), (2, 0));
        // Without heels, one vote for the lower ankles.
        assert_eq!(votes(&person(&BODY_25B, false)), (0, 1));
        assert_eq!(votes(&person(&BODY_25, false)), (1, 0));
        // Nothing from a COCO detection or one without ankles.
        assert_eq!(votes(&person(&BODY_25B, true)[..17]), (0, 0));
        let mut no_ankles = person(&BODY_25, false);
        no_ankles[11] = [0.0; 3];
        assert_eq!(votes(&no_ankles), (0, 0));
        // Both layouts read the same 17 joints from the same person, but the head.
        let (a, b) = (
            map_keypoints(SourceLayout::Body25b, &person(&BODY_25B, true)),
            map_keypoints(SourceLayout::Body25, &person(&BODY_25, true)),
        );
        for j in (0..JOINT_COUNT).filter(|&j| JOINT_NAMES[j] != "head") {
            let (a, b) = (a[j].unwrap(), b[j].unwrap());
            assert!(
                (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12,
                "{}",
                JOINT_NAMES[j]
            );
        }
    }

    /// HALPE_26 and COCO-133 begin with COCO's 17 keypoints; HALPE_26's head is its own head
    /// top (as BODY_25B's), COCO-133's the ears' mean (as COCO-17's), and neither reads
    /// anything past the first 17 but HALPE_26's head. BlazePose, in its own order, reads as
    /// COCO-17.
    #[test]
    fn halpe_26_coco_133_and_blazepose_read_the_same_joints_as_body_25b_and_coco_17() {
        let mut halpe: Vec<&str> = BODY_25B[..17].to_vec();
        halpe.extend([
            "head_top",
            "neck",
            "mid_hip",
            "l_big_toe",
            "r_big_toe",
            "l_small_toe",
            "r_small_toe",
            "l_heel",
            "r_heel",
        ]);
        let halpe: Vec<[f64; 3]> = halpe.iter().map(|n| standing(n)).collect();
        assert_eq!(
            SourceLayout::from_keypoint_count(halpe.len()),
            Some(SourceLayout::Halpe26)
        );
        let body25b = person(&BODY_25B, true);
        assert_eq!(
            map_keypoints(SourceLayout::Halpe26, &halpe),
            map_keypoints(SourceLayout::Body25b, &body25b)
        );
        // HALPE_68 and HALPE_136: HALPE_26, then hands and face far from any joint.
        for (count, layout) in [(68, SourceLayout::Halpe68), (136, SourceLayout::Halpe136)] {
            let mut longer = halpe.clone();
            longer.resize(count, [500.0, 500.0, 0.9]);
            assert_eq!(SourceLayout::from_keypoint_count(count), Some(layout));
            assert_eq!(
                map_keypoints(layout, &longer),
                map_keypoints(SourceLayout::Halpe26, &halpe)
            );
            assert!(!layout.head_is_ears());
        }
        // COCO-133: the feet, then 110 face and hand keypoints far from any joint.
        let mut coco133: Vec<[f64; 3]> = body25b[..17].to_vec();
        coco133.extend(FEET.iter().map(|n| standing(n)));
        coco133.extend([[500.0, 500.0, 0.9]; 110]);
        assert_eq!(
            SourceLayout::from_keypoint_count(coco133.len()),
            Some(SourceLayout::Coco133)
        );
        let coco = map_keypoints(SourceLayout::Coco133, &coco133);
        assert_eq!(coco, map_keypoints(SourceLayout::Coco17, &body25b[..17]));
        let head = JOINT_NAMES.iter().position(|&n| n == "head").unwrap();
        assert_eq!(coco[head], Some([0.0, 9.0, 0.9]), "the ears' mean");
        assert!(SourceLayout::Coco133.head_is_ears() && !SourceLayout::Halpe26.head_is_ears());
        // BlazePose: its own order; the eyes' inner and outer corners, the mouth and the
        // fingers far from any joint.
        let blaze: Vec<[f64; 3]> = [
            "nose",
            "",
            "l_eye",
            "",
            "",
            "r_eye",
            "",
            "l_ear",
            "r_ear",
            "",
            "",
            "l_shoulder",
            "r_shoulder",
            "l_elbow",
            "r_elbow",
            "l_wrist",
            "r_wrist",
            "",
            "",
            "",
            "",
            "",
            "",
            "l_hip",
            "r_hip",
            "l_knee",
            "r_knee",
            "l_ankle",
            "r_ankle",
            "l_heel",
            "r_heel",
            "l_big_toe",
            "r_big_toe",
        ]
        .iter()
        .map(|n| if n.is_empty() { [500.0, 500.0, 0.9] } else { standing(n) })
        .collect();
        assert_eq!(
            SourceLayout::from_keypoint_count(blaze.len()),
            Some(SourceLayout::BlazePose)
        );
        assert_eq!(map_keypoints(SourceLayout::BlazePose, &blaze), coco);
        assert!(SourceLayout::BlazePose.head_is_ears());
        // Only 25-keypoint detections vote on BODY_25 against BODY_25B.
        let mut votes = LayoutVotes::default();
        votes.add(&halpe);
        votes.add(&coco133);
        votes.add(&blaze);
        assert_eq!(votes, LayoutVotes::default());
    }

    #[test]
    fn the_votes_decide_only_by_four_in_five_of_at_least_five() {
        let decided = |body25, body25b| LayoutVotes { body25, body25b }.decided();
        assert_eq!(decided(4, 0), None);
        assert_eq!(decided(5, 0), Some(SourceLayout::Body25));
        assert_eq!(decided(8, 2), Some(SourceLayout::Body25));
        assert_eq!(decided(7, 3), None);
        assert_eq!(decided(1, 4), Some(SourceLayout::Body25b));
        assert_eq!(decided(0, 800), Some(SourceLayout::Body25b));
    }

    #[test]
    fn bones_form_a_tree_over_all_joints() {
        let mut reached = [false; JOINT_COUNT];
        reached[0] = true;
        for &(a, b) in &BONES {
            assert!(reached[a], "bone ({a},{b}) starts at an unreached joint");
            reached[b] = true;
        }
        assert!(reached.iter().all(|&r| r));
    }

    #[test]
    fn derived_joints_need_all_sources() {
        let mut k = vec![[0.0; 3]; 25];
        k[11] = [10.0, 20.0, 0.8];
        k[12] = [30.0, 20.0, 0.6];
        let mapped = map_keypoints(SourceLayout::Body25b, &k);
        assert_eq!(mapped[0], Some([20.0, 20.0, 0.6]));
        assert_eq!(mapped[1], Some([30.0, 20.0, 0.6]));
        assert_eq!(mapped[8], None);
    }
}
