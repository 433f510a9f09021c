// The CMU skeleton → Unity humanoid table: the only place the mapping is written
// (docs/bridges.md prints it). Rows list parents before children. A CMU joint sits at the start
// of its ASF bone (the tip of its parent's), so "lfemur" is the hip, "ltibia" the knee, "lfoot"
// the ankle, "lhumerus" the shoulder, "lradius" the elbow and "lhand" the wrist (CMU's lwrist is
// the forearm's far half: its one DOF is the forearm's twist, folded into LowerArm).
#include "posecast/bridge/humanoid.h"

namespace posecast::bridge {
namespace {

using enum TPoseDirection;

constexpr HumanoidBoneMapping kCmu[] = {
    // bone, parent, joint, rotation joint, aim, T-pose direction, required, folds
    {"Hips", "", "root", "root", "", kActorRest, true, "root, lhipjoint, rhipjoint"},
    {"LeftUpperLeg", "Hips", "lfemur", "lfemur", "LeftLowerLeg", kDown, true, "lfemur"},
    {"LeftLowerLeg", "LeftUpperLeg", "ltibia", "ltibia", "LeftFoot", kDown, true, "ltibia"},
    {"LeftFoot", "LeftLowerLeg", "lfoot", "lfoot", "LeftToes", kKeepParent, true, "lfoot"},
    {"LeftToes", "LeftFoot", "ltoes", "ltoes", "", kKeepParent, true, "ltoes"},
    {"RightUpperLeg", "Hips", "rfemur", "rfemur", "RightLowerLeg", kDown, true, "rfemur"},
    {"RightLowerLeg", "RightUpperLeg", "rtibia", "rtibia", "RightFoot", kDown, true, "rtibia"},
    {"RightFoot", "RightLowerLeg", "rfoot", "rfoot", "RightToes", kKeepParent, true, "rfoot"},
    {"RightToes", "RightFoot", "rtoes", "rtoes", "", kKeepParent, true, "rtoes"},
    {"Spine", "Hips", "lowerback", "lowerback", "Chest", kUp, true, "lowerback"},
    {"Chest", "Spine", "upperback", "upperback", "UpperChest", kUp, true, "upperback"},
    {"UpperChest", "Chest", "thorax", "thorax", "Neck", kUp, true, "thorax"},
    {"Neck", "UpperChest", "lowerneck", "upperneck", "Head", kUp, true, "lowerneck, upperneck"},
    {"Head", "Neck", "head", "head", "", kKeepParent, true, "head"},
    {"LeftShoulder", "UpperChest", "lclavicle", "lclavicle", "LeftUpperArm", kActorLeft, true,
     "lclavicle"},
    {"LeftUpperArm", "LeftShoulder", "lhumerus", "lhumerus", "LeftLowerArm", kActorLeft, true,
     "lhumerus"},
    {"LeftLowerArm", "LeftUpperArm", "lradius", "lwrist", "LeftHand", kActorLeft, true,
     "lradius, lwrist"},
    {"LeftHand", "LeftLowerArm", "lhand", "lhand", "LeftMiddleProximal", kActorLeft, true, "lhand"},
    {"LeftThumbProximal", "LeftHand", "lthumb", "lthumb", "", kKeepParent, false, "lthumb"},
    {"LeftIndexProximal", "LeftHand", "lfingers", "lfingers", "", kKeepParent, false, "lfingers"},
    {"LeftMiddleProximal", "LeftHand", "lfingers", "lfingers", "", kKeepParent, false, "lfingers"},
    {"LeftRingProximal", "LeftHand", "lfingers", "lfingers", "", kKeepParent, false, "lfingers"},
    {"LeftLittleProximal", "LeftHand", "lfingers", "lfingers", "", kKeepParent, false, "lfingers"},
    {"RightShoulder", "UpperChest", "rclavicle", "rclavicle", "RightUpperArm", kActorRight, true,
     "rclavicle"},
    {"RightUpperArm", "RightShoulder", "rhumerus", "rhumerus", "RightLowerArm", kActorRight, true,
     "rhumerus"},
    {"RightLowerArm", "RightUpperArm", "rradius", "rwrist", "RightHand", kActorRight, true,
     "rradius, rwrist"},
    {"RightHand", "RightLowerArm", "rhand", "rhand", "RightMiddleProximal", kActorRight, true,
     "rhand"},
    {"RightThumbProximal", "RightHand", "rthumb", "rthumb", "", kKeepParent, false, "rthumb"},
    {"RightIndexProximal", "RightHand", "rfingers", "rfingers", "", kKeepParent, false, "rfingers"},
    {"RightMiddleProximal", "RightHand", "rfingers", "rfingers", "", kKeepParent, false,
     "rfingers"},
    {"RightRingProximal", "RightHand", "rfingers", "rfingers", "", kKeepParent, false, "rfingers"},
    {"RightLittleProximal", "RightHand", "rfingers", "rfingers", "", kKeepParent, false,
     "rfingers"},
};

}  // namespace

std::span<const HumanoidBoneMapping> CmuHumanoidMap() { return kCmu; }

}  // namespace posecast::bridge
