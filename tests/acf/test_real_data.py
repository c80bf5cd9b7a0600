import os
from pathlib import Path

import numpy as np
import pytest

from workbench.acf import AcfOptions, train_detector
from workbench.acf.evaluate import evaluate_detector

DATA = Path(os.environ.get("SCENE_WORKBENCH_DATA",
                           Path(__file__).resolve().parents[2].parent / "shared" / "data"))
SIGNS = DATA / "exitsigns" / "boxes.csv"


@pytest.mark.skipif(not SIGNS.is_file(), reason=f"real exit-sign data not found at {SIGNS} "
                    "(set SCENE_WORKBENCH_DATA)")
def test_exit_signs_held_out_ap_is_useful():
    from workbench.datasets import load

    ds = load(f"csv:{SIGNS}?classes=Exit_sign:sign&strict=0")
    idx = np.random.default_rng(0).permutation(len(ds))
    train, test = ds.subset(idx[:40].tolist()), ds.subset(idx[40:80].tolist())
    det = train_detector(train, classes=["sign"], progress=False, rng=0,
                         options=AcfOptions(n_weak=(16, 64), n_neg=1000, n_acc_neg=2000,
                                            n_jitter=2))
    res = evaluate_detector(det, test)["sign"]
    assert res.n_gt == 40
    assert res.ap_voc > 0.5
