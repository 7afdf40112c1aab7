"""Which joints, actuators, site and geoms of a MuJoCo model are the arm.

:func:`bind_arm` resolves the names the controller is given (prefixed ones, such as
``arm/joint1`` from ``dm_control.mjcf`` composition, work) into ids and state
addresses once, checks them, and returns an :class:`ArmBinding`; :func:`resolve_home`
finds the arm's home pose; :func:`geom_ids` resolves geom names; :func:`scene_arguments`
gives the names (and the arm's spec) of a scene composed by
:func:`envs.robot.scene.build_scene`. An unknown name
raises :class:`envs.exceptions.UnknownNameError` listing the names the model has.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from envs.exceptions import ConfigError, UnknownNameError
from envs.robot._util import as_index

__all__ = ["ArmBinding", "bind_arm", "geom_ids", "name2id", "resolve_home", "scene_arguments"]

_KINDS = {
    "joint": "njnt",
    "actuator": "nu",
    "site": "nsite",
    "geom": "ngeom",
    "keyframe": "nkey",
}


@dataclass(frozen=True, eq=False)
class ArmBinding:
    """The arm's names resolved in one model (ids and addresses, base to flange).

    Attributes:
        joint_names: The arm's hinge (or slide) joints, shape (n,).
        actuator_names: One actuator per joint, same order.
        site_name: The end-effector site.
        joint_ids: Joint ids, shape (n,).
        qadr: The joints' ``qpos`` addresses, shape (n,).
        vadr: The joints' ``qvel`` (dof) addresses, shape (n,).
        actuator_ids: Actuator ids, shape (n,).
        site_id: The end-effector site's id.
        qi: Index of the joints in ``qpos``: a slice (indexing gives views) when the
            addresses are consecutive, else ``qadr``.
        vi: The same for ``qvel``.
    """

    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    site_name: str
    joint_ids: np.ndarray
    qadr: np.ndarray
    vadr: np.ndarray
    actuator_ids: np.ndarray
    site_id: int
    qi: slice | np.ndarray
    vi: slice | np.ndarray

    @property
    def n_joints(self) -> int:
        """Number of arm joints."""
        return len(self.joint_names)


def name2id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, kind: str) -> int:
    """The id of a named object of ``model``.

    Args:
        model: The MuJoCo model.
        obj: The object type.
        name: Its (full, possibly prefixed) name.
        kind: ``"joint"``, ``"actuator"``, ``"site"``, ``"geom"`` or ``"keyframe"``
            (for the error message).

    Returns:
        The object's id.

    Raises:
        UnknownNameError: No such object; the message lists the available names.
    """
    idx = mujoco.mj_name2id(model, obj, name)
    if idx < 0:
        count = getattr(model, _KINDS[kind])
        names = [mujoco.mj_id2name(model, obj, i) or f"<{i}>" for i in range(count)]
        shown = ", ".join(names[:30]) + (" ..." if len(names) > 30 else "")
        raise UnknownNameError(f"unknown {kind} {name!r}; available: {shown}")
    return idx


def bind_arm(
    model: mujoco.MjModel,
    joint_names: Sequence[str],
    actuator_names: Sequence[str],
    site_name: str,
) -> ArmBinding:
    """Resolve and check the arm's joints, actuators and end-effector site.

    Args:
        model: MuJoCo model holding the arm.
        joint_names: The arm's hinge (or slide) joints, base to flange.
        actuator_names: One actuator per joint, same order; each must drive its joint.
        site_name: End-effector site.

    Returns:
        The :class:`ArmBinding`.

    Raises:
        UnknownNameError: A joint, actuator or site name is unknown.
        ConfigError: No joints, not one actuator per joint, a joint that is not a
            hinge or slide, or an actuator that does not drive its joint.
    """
    n = len(joint_names)
    if n == 0 or len(actuator_names) != n:
        raise ConfigError(
            f"need one actuator per joint; got {n} joints and {len(actuator_names)} actuators"
        )
    jnt_ids = np.array([name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in joint_names])
    for j, jid in zip(joint_names, jnt_ids, strict=True):
        if int(model.jnt_type[jid]) not in (
            int(mujoco.mjtJoint.mjJNT_HINGE),
            int(mujoco.mjtJoint.mjJNT_SLIDE),
        ):
            raise ConfigError(f"joint {j!r} must be a hinge or slide joint")
    qadr = model.jnt_qposadr[jnt_ids].copy()
    vadr = model.jnt_dofadr[jnt_ids].copy()
    act_ids = np.array(
        [name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a, "actuator") for a in actuator_names]
    )
    for a, aid, jid in zip(actuator_names, act_ids, jnt_ids, strict=True):
        if int(model.actuator_trntype[aid]) != int(mujoco.mjtTrn.mjTRN_JOINT) or int(
            model.actuator_trnid[aid, 0]
        ) != int(jid):
            raise ConfigError(f"actuator {a!r} must drive joint {model.joint(jid).name!r}")
    site_id = name2id(model, mujoco.mjtObj.mjOBJ_SITE, site_name, "site")
    return ArmBinding(
        joint_names=tuple(joint_names),
        actuator_names=tuple(actuator_names),
        site_name=site_name,
        joint_ids=jnt_ids,
        qadr=qadr,
        vadr=vadr,
        actuator_ids=act_ids,
        site_id=site_id,
        qi=as_index(qadr),
        vi=as_index(vadr),
    )


def geom_ids(model: mujoco.MjModel, names: Sequence[str]) -> list[int]:
    """The ids of named geoms.

    Raises:
        UnknownNameError: A geom name is unknown.
    """
    return [name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g, "geom") for g in names]


def resolve_home(
    model: mujoco.MjModel, arm: ArmBinding, home_q: npt.ArrayLike | None
) -> np.ndarray:
    """The arm's home pose, shape (n,), [rad] (a new array).

    Args:
        model: The MuJoCo model.
        arm: The arm's binding in it.
        home_q: An explicit home pose, shape (n,), [rad]; None looks for the keyframe
            ``<prefix>home`` (the prefix of the first joint's name, before ``joint1``),
            then ``home``, and falls back on the joints' ``qpos0``.

    Raises:
        ConfigError: ``home_q`` is not finite or not of shape (n,).
    """
    n = arm.n_joints
    if home_q is not None:
        q = np.asarray(home_q, dtype=float)
        if q.shape != (n,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"home_q must be finite with shape ({n},); got {q.shape}")
        return q.copy()
    first = arm.joint_names[0]
    prefix = first[: -len("joint1")] if first.endswith("1") else ""
    for key in (f"{prefix}home", "home"):
        kid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, key)
        if kid >= 0:
            return model.key_qpos[kid, arm.qadr].copy()
    return model.qpos0[arm.qadr].copy()


def scene_arguments(names: Any, avoid: Sequence[str] | None = None) -> dict[str, Any]:
    """The controller's arm arguments for a scene composed by ``build_scene``.

    Takes the prefixed names, the arm's home pose, velocity limits and pinocchio
    model (placed at the scene's base pose) from the arm's spec.

    Args:
        names: The scene's :class:`envs.robot.scene.SceneNames`.
        avoid: Geoms to keep away from. Default: the table and the obstacles (not
            the polishing surface, which the tool must touch).

    Returns:
        Keyword arguments of :class:`envs.robot.controller.CartesianVelocityController`
        (all but ``config``).
    """
    from envs.robot.arms import (  # (lazy: arms imports pinocchio models)
        arm_spec,
        pinocchio_model,
    )

    spec = arm_spec(names.arm)
    if avoid is None:
        avoid = tuple(names.table_geoms) + tuple(names.obstacle_geoms)
    return {
        "joint_names": names.joints,
        "actuator_names": names.actuators,
        "site_name": names.site,
        "home_q": spec.home_q,
        "obstacle_geoms": avoid,
        "arm_geoms": names.arm_collision_geoms,
        "pinocchio_model": pinocchio_model(names.arm, base_pose=names.base_pose),
        "velocity_limits": spec.velocity_limits,
    }
