"""Aligning a rig's film image to its clear twin (:func:`register`): ECC or a feature homography."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError


@dataclass
class Registration:
    """Result of aligning a shadow image to its clear twin.

    Attributes:
        image: the shadow image warped into the clear image's frame (HxWx3 uint8).
        homography: 3x3 matrix mapping clear-image pixels to shadow-image pixels.
        method: ``"ecc"`` or ``"features"``.
        residual: ECC: 1 − the final enhanced correlation coefficient (0 is a perfect
            match of the normalised images); features: the median reprojection error of
            the inlier matches, in pixels.
        inliers: feature matches consistent with the homography (features only).
        valid: (H, W) bool mask of the clear frame covered by the warped shadow image.
    """

    image: np.ndarray
    homography: np.ndarray
    method: str
    residual: float
    inliers: int = 0
    valid: np.ndarray | None = None


def _grey_normalised(rgb: np.ndarray, scale: float) -> np.ndarray:
    g = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    if scale != 1.0:
        g = cv2.resize(g, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    # Film lowers contrast; CLAHE brings both views to comparable local contrast.
    return cv2.createCLAHE(clipLimit=3.0, tileGridSize=(8, 8)).apply(g)


def register(shadow: np.ndarray, clear: np.ndarray, method: str = "ecc", max_side: int = 640) -> Registration:
    """Align a rig's shadow image to its clear twin with a homography.

    Args:
        shadow, clear: HxWx3 uint8 RGB (sizes may differ).
        method: ``"ecc"`` (Evangelidis & Psarakis 2008, cv2.findTransformECC; robust to the
            film's contrast loss) or ``"features"`` (ORB keypoints + RANSAC homography).
        max_side: images are aligned at this size at most, then the homography is scaled.

    Raises:
        InputError: the alignment did not converge or found too few matches.
    """
    h, w = clear.shape[:2]
    scale = min(1.0, max_side / max(h, w, *shadow.shape[:2]))
    gc, gs = _grey_normalised(clear, scale), _grey_normalised(shadow, scale)
    if method == "ecc":
        warp = np.eye(3, dtype=np.float32)
        criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
        try:
            rho, warp = cv2.findTransformECC(gc.astype(np.float32), gs.astype(np.float32), warp,
                                             cv2.MOTION_HOMOGRAPHY, criteria, None, 5)
        except cv2.error as exc:
            raise InputError(f"ECC registration did not converge ({str(exc).strip().splitlines()[-1]})") from None
        residual, inliers = 1.0 - float(rho), 0
        hom = warp.astype(np.float64)
    elif method == "features":
        orb = cv2.ORB_create(4000)
        kc, dc = orb.detectAndCompute(gc, None)
        ks, ds = orb.detectAndCompute(gs, None)
        if dc is None or ds is None or len(kc) < 8 or len(ks) < 8:
            raise InputError("feature registration found too few keypoints (the film may be too strong; try method='ecc')")
        matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(dc, ds)
        if len(matches) < 8:
            raise InputError(f"feature registration found only {len(matches)} matches")
        pc = np.float32([kc[m.queryIdx].pt for m in matches])
        ps = np.float32([ks[m.trainIdx].pt for m in matches])
        hom, mask = cv2.findHomography(pc, ps, cv2.RANSAC, 3.0)
        if hom is None:
            raise InputError("feature registration found no consistent homography")
        inl = mask.ravel().astype(bool)
        proj = cv2.perspectiveTransform(pc[inl][None], hom)[0]
        residual = float(np.median(np.linalg.norm(proj - ps[inl], axis=1))) / scale
        inliers = int(inl.sum())
    else:
        raise ValueError(f"unknown registration method {method!r} (ecc or features)")
    s = np.diag([scale, scale, 1.0])
    hom_full = np.linalg.inv(s) @ hom @ s
    warped = cv2.warpPerspective(shadow, hom_full, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                 borderMode=cv2.BORDER_REPLICATE)
    valid = cv2.warpPerspective(np.full(shadow.shape[:2], 255, np.uint8), hom_full, (w, h),
                                flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP) > 0
    return Registration(warped, hom_full, method, residual, inliers, valid)
