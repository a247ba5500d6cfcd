//! The working joint layout (Human3.6M's 17 joints) and how other layouts map onto it.
//!
//! | # | joint | from OpenPose BODY_25B | from COCO-17 | from a Pose2Sim TRC |
//! |---|-------|------------------------|--------------|---------------------|
//! | 0 | pelvis | mean(LHip 11, RHip 12) | mean(11, 12) | mean(LHip, RHip) |
//! | 1–3 | r_hip, r_knee, r_ankle | 12, 14, 16 | 12, 14, 16 | RHip, RKnee, RAnkle |
//! | 4–6 | l_hip, l_knee, l_ankle | 11, 13, 15 | 11, 13, 15 | LHip, LKnee, LAnkle |
//! | 7 | spine | mean(shoulders, hips) | mean(5, 6, 11, 12) | mean(shoulders, hips) |
//! | 8 | thorax | mean(LShoulder 5, RShoulder 6) | mean(5, 6) | mean(LShoulder, RShoulder) |
//! | 9 | neck_nose | Nose 0 | 0 | Nose |
//! | 10 | head | HeadTop 18 | mean(LEar 3, REar 4) | Head |
//! | 11–13 | l_shoulder, l_elbow, l_wrist | 5, 7, 9 | 5, 7, 9 | LShoulder, LElbow, LWrist |
//! | 14–16 | r_shoulder, r_elbow, r_wrist | 6, 8, 10 | 6, 8, 10 | RShoulder, RElbow, RWrist |
//!
//! BODY_25B's first 17 keypoints are COCO's; it adds UpperNeck (17), HeadTop (18) and six foot
//! points (19–24), which are not used.
//!
//! # Pitfalls
//! - A derived joint (pelvis, spine, thorax) is the mean of its sources in the image; that is
//!   the projection of the 3D mean only up to perspective, a sub-pixel effect at body scale.
//!   It exists only where all its sources were detected, with the smallest of their
//!   confidences.
//! - The original OpenPose BODY_25 also has 25 keypoints but a different order (Neck at 1,
//!   MidHip at 8). A 25-keypoint file is read as BODY_25B, the layout Pose2Sim uses.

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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceLayout {
    Body25b,
    Coco17,
}

impl SourceLayout {
    pub fn from_keypoint_count(count: usize) -> Option<Self> {
        match count {
            25 => Some(Self::Body25b),
            17 => Some(Self::Coco17),
            _ => None,
        }
    }

    pub fn keypoint_count(self) -> usize {
        match self {
            Self::Body25b => 25,
            Self::Coco17 => 17,
        }
    }

    /// For each of the 17 joints, the source keypoints it is the mean of.
    pub fn sources(self) -> [&'static [usize]; JOINT_COUNT] {
        let head: &'static [usize] = match self {
            Self::Body25b => &[18],
            Self::Coco17 => &[3, 4],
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
