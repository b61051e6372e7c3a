r"""Forward kinematics of a 6-axis DH chain and the cable-length Jacobian w.r.t. its parameters.

Link i (standard DH, with the Hayati extension for parallel axes):

    T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i) = Rz(q_i) K_i

and the tool point (the cable hook) is p = o_6 + R_6 h, with h in the flange frame. For
fixed poses the joint factors Rz(q_i) never change, so `JointChain` computes them once
and each evaluation only rebuilds the six parameter factors K_i. Everything is
vectorised over the N poses (and over M parameter sets where a method needs it); the
only Python loop runs over the six links.

The derivatives of p follow from the screw geometry of each elementary motion
(Hollerbach & Wampler, "The calibration index and taxonomy for robot kinematic
calibration methods", IJRR 1996): with z_{i-1}, o_{i-1} the axis and origin of the frame
before link i, x_i' the x axis after Rz (the common normal), y_i the y axis after Rx,

    dp/dtheta_i = z_{i-1} x (p - o_{i-1})     dp/dd_i    = z_{i-1}
    dp/da_i     = x_i'                         dp/dalpha_i = x_i' x (p - o_i)
    dp/dbeta_i  = y_i x (p - o_i)              dp/dh       = R_6

A cable length only needs u . dp for the cable direction u of each pose, which
`directional_jacobian` forms with the scalar triple product u . (w x m) = w . (m x u).
Frame arrays are stored component-major, (6 links, 3 components, N poses), so every
product is a contiguous elementwise operation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.robots import Robot

# Per-link Jacobian blocks, in this order.
LINK_PARAMETERS = ("a", "d", "alpha", "theta", "beta")


@dataclass(frozen=True)
class Geometry:
    """One kinematic parameter set: DH values per link (shape (6,), or (M, 6) for M sets)
    and the tool point (hook) in the flange frame (shape (3,) or (M, 3)). mm and rad."""

    a_mm: np.ndarray
    d_mm: np.ndarray
    alpha_rad: np.ndarray
    theta_offset_rad: np.ndarray
    beta_rad: np.ndarray
    hook_mm: np.ndarray

    @classmethod
    def nominal(cls, robot: Robot, hook_mm: np.ndarray | None = None) -> Geometry:
        return cls(
            a_mm=robot.a_mm,
            d_mm=robot.d_mm,
            alpha_rad=robot.alpha_rad,
            theta_offset_rad=robot.theta_offset_rad,
            beta_rad=np.zeros(robot.n_joints),
            hook_mm=np.zeros(3) if hook_mm is None else np.asarray(hook_mm, float),
        )


@dataclass(frozen=True)
class ChainFrames:
    """What the Jacobian needs from one forward pass, component-major (see module doc)."""

    position_mm: np.ndarray  # (3, N) tool point p
    flange_columns: np.ndarray  # (3, 3, N) columns of R_6: [column, component, pose]
    origins: np.ndarray  # (7, 3, N) o_0 (the base origin) .. o_6
    z_before: np.ndarray  # (6, 3, N) z_{i-1}
    x_normal: np.ndarray  # (6, 3, N) x_i'
    y_after_alpha: np.ndarray  # (6, 3, N) y_i


def _link_constants(geometry: Geometry, out: np.ndarray | None = None) -> np.ndarray:
    """K_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i) as (..., 6, 4, 4).

    `out`, if given, is a zeroed array (or a view of one) of that shape to fill.
    """
    a_mm, d_mm = np.broadcast_arrays(geometry.a_mm, geometry.d_mm)
    angles = np.stack(
        np.broadcast_arrays(geometry.alpha_rad, geometry.theta_offset_rad, geometry.beta_rad)
    )
    (ca, ct, cb), (sa, st, sb) = np.cos(angles), np.sin(angles)
    sa_sb, sa_cb = sa * sb, sa * cb
    m = np.zeros((*a_mm.shape, 4, 4)) if out is None else out
    m[..., 0, 0] = ct * cb - st * sa_sb
    m[..., 0, 1] = -st * ca
    m[..., 0, 2] = ct * sb + st * sa_cb
    m[..., 0, 3] = ct * a_mm
    m[..., 1, 0] = st * cb + ct * sa_sb
    m[..., 1, 1] = ct * ca
    m[..., 1, 2] = st * sb - ct * sa_cb
    m[..., 1, 3] = st * a_mm
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2], m[..., 2, 3] = -ca * sb, sa, ca * cb, d_mm
    m[..., 3, 3] = 1.0
    return m


class JointChain:
    """Forward kinematics of fixed poses q_rad (N, 6): the joint factors are computed once.

    Identification evaluates the same poses hundreds of times with different parameters,
    so only the six parameter factors K_i are rebuilt per call.
    """

    def __init__(self, q_rad: np.ndarray):
        self.q_rad = np.atleast_2d(np.asarray(q_rad, float))
        c, s = np.cos(self.q_rad.T), np.sin(self.q_rad.T)  # (6, N)
        # Rz(q_i) mixes two rows of a point array, c (x; y) + s (-y; x), and two columns
        # of a transform, c (x, y) - s (-y, x).
        self._cos = np.stack([c, c], axis=1)[:, :, None, :]  # (6, 2, 1, N)
        self._sin_rows = np.stack([-s, s], axis=1)[:, :, None, :]
        self._identity = np.broadcast_to(np.eye(4)[:, :, None], (4, 4, self.n_poses))

    @property
    def n_poses(self) -> int:
        return int(self.q_rad.shape[0])

    def pose(self, index: int) -> JointChain:
        """The chain of one pose (N = 1), sharing this chain's precomputed factors."""
        one = JointChain.__new__(JointChain)
        one.q_rad = self.q_rad[index : index + 1]
        for name in ("_cos", "_sin_rows", "_identity"):
            setattr(one, name, getattr(self, name)[..., index : index + 1])
        return one

    def positions_mm(self, geometry: Geometry) -> np.ndarray:
        """Tool points p = T_1 ... T_6 [h; 1] in mm: (N, 3), or (M, N, 3) for M sets.

        Evaluated from the hook inward on homogeneous points held component-major,
        (4, N) or (4, M, N), so each link is one small matrix product and one mixing of
        two rows by Rz(q_i).
        """
        hook = np.asarray(geometry.hook_mm, float)
        if hook.ndim == 1:
            constants = _link_constants(geometry)  # (6, 4, 4)
            point = np.ones((4, self.n_poses))
            point[:3] = hook[:, None]
            for i in range(5, -1, -1):
                point = constants[i] @ point
                point[:2] = self._cos[i, :, 0] * point[:2] + self._sin_rows[i, :, 0] * point[1::-1]
            return point[:3].T
        n_sets = hook.shape[0]
        constants = np.zeros((6, 4, 4, n_sets))  # [link, row, column, set]
        _link_constants(geometry, out=constants.transpose(3, 0, 1, 2))
        point = np.ones((4, n_sets, self.n_poses))
        point[:3] = hook.T[:, :, None]
        for i in range(5, -1, -1):
            point = np.einsum("ijm,jmn->imn", constants[i], point)
            point[:2] = self._cos[i] * point[:2] + self._sin_rows[i] * point[1::-1]
        return point[:3].transpose(1, 2, 0)

    def frames(self, geometry: Geometry) -> ChainFrames:
        """One forward pass for one parameter set, keeping what `directional_jacobian` needs.

        Transforms are held column-major, (4 columns, 4 rows, N): right-multiplying by
        Rz(q_i) mixes the first two columns, and by K_i is one matrix product. That product
        also carries a fifth column, x_i' = (T_{i-1} Rz(q_i)) [cos theta_i, sin theta_i, 0, 0],
        the x axis after Rz(theta_i + q_i).
        """
        theta = np.asarray(geometry.theta_offset_rad, float)
        factors = np.zeros((6, 4, 5))  # [K_i | x_i' in the frame after Rz(q_i)]
        factors[:, :, :4] = _link_constants(geometry)
        factors[:, 0, 4], factors[:, 1, 4] = np.cos(theta), np.sin(theta)
        n = self.n_poses
        chain = np.empty((6, 5, 4, n))  # [link, column of T_i then x_i', row, pose]
        joint = np.empty((4, 4, n))
        previous = self._identity
        for i in range(6):
            np.multiply(self._cos[i], previous[:2], out=joint[:2])
            joint[:2] -= self._sin_rows[i] * previous[1::-1]
            joint[2:] = previous[2:]
            np.matmul(factors[i].T, joint.reshape(4, 4 * n), out=chain[i].reshape(5, 4 * n))
            previous = chain[i, :4]
        origins = np.zeros((7, 3, n))
        origins[1:] = chain[:, 3, :3]
        z_before = np.empty((6, 3, n))
        z_before[0] = np.array([0.0, 0.0, 1.0])[:, None]
        z_before[1:] = chain[:5, 2, :3]
        flange = chain[5, :3, :3]
        hook = np.asarray(geometry.hook_mm, float)
        position = origins[6] + (hook @ flange.reshape(3, 3 * n)).reshape(3, n)
        return ChainFrames(
            position_mm=position,
            flange_columns=flange,
            origins=origins,
            z_before=z_before,
            x_normal=chain[:, 4, :3],
            y_after_alpha=chain[:, 1, :3],
        )


def forward_position_mm(q_rad: np.ndarray, geometry: Geometry) -> np.ndarray:
    """Tool point positions (N, 3) in mm for joint angles q_rad (N, 6)."""
    return JointChain(q_rad).positions_mm(geometry)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u x v over axis -2, the component axis of (..., 3, N) arrays (np.cross is slower)."""
    u0, u1, u2 = u[..., 0, :], u[..., 1, :], u[..., 2, :]
    v0, v1, v2 = v[..., 0, :], v[..., 1, :], v[..., 2, :]
    return np.stack([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0], axis=-2)


def directional_jacobian(
    frames: ChainFrames, direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """d(u . p)/d(link parameters) as (5, 6, N) in LINK_PARAMETERS order, and d(u . p)/dh
    as (3, N), for a unit direction u (3, N) per pose.

    The lever of link i's rotations is m = p - o_{i-1} (theta) or p - o_i (alpha, beta);
    all seven m x u come from one cross product. Units: mm/mm for a, d, h; mm/rad for
    alpha, theta, beta.
    """
    u = direction
    turns = _cross(frames.position_mm - frames.origins, u)  # (p - o_k) x u, (7, 3, N)
    blocks = np.empty((5, 6, u.shape[-1]))
    np.einsum("lkn,kn->ln", frames.x_normal, u, out=blocks[0])
    np.einsum("lkn,kn->ln", frames.z_before, u, out=blocks[1])
    np.einsum("lkn,lkn->ln", frames.x_normal, turns[1:], out=blocks[2])
    np.einsum("lkn,lkn->ln", frames.z_before, turns[:6], out=blocks[3])
    np.einsum("lkn,lkn->ln", frames.y_after_alpha, turns[1:], out=blocks[4])
    return blocks, np.einsum("jkn,kn->jn", frames.flange_columns, u)
