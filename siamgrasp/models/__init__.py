"""Neural networks of the method and their losses (no simulator imports here).

- `siamese`: the Siamese network of Table I and its input preprocessing.
- `contrastive`: the contrastive loss of Eq. 3-5.
- `teaching`: the pixel-difference teaching signal y (Section III-D), numpy only.
- `grasp_score`: the grasp score S of Eq. 6 and ranking figures, numpy only.
- `sn_training`: pre-training and online training of the SN (Algorithm 1), batched scoring.
- `checkpoint`: safetensors + JSON checkpoints (never pickle), shared by every model.

Submodules are imported explicitly (`from siamgrasp.models.siamese import SiameseNet`) so that
importing this package stays cheap.
"""
