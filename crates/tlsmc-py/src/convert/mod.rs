//! Conversions shared by every class: the joint-count enums and their dispatch (`joints`), values
//! in and out (`values`), and keyword parameters of the core's parameter structs (`params`).
//! The items are used as `crate::convert::…`.

/// The joint counts the Python classes support (7: the Panda and the iiwa; the paper's robot has 6).
pub const MAX_JOINTS: usize = 7;

mod joints;
mod params;
mod values;

pub use joints::{bad_joint_count, infer_joints, joint_count, joint_count_opt, joints_text, Pick};
pub(crate) use joints::{build_joints, dispatch, joints_enum};
pub use params::{apply_params, params_to_dict, set_param_py, unknown_keyword, Param};
pub use values::{array, input_vec, kwargs_list, param_vec, Count, Pair, Real};
