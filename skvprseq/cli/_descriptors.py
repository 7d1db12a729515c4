"""``--descriptor SPEC`` and ``--cache DIR``: how the commands describe folders of images, and
the cache that spares a second run describing them again."""

import argparse
from pathlib import Path

DEFAULT_DESCRIPTOR = "thumbnail"


def descriptor_type(text):
    """An argparse type: a descriptor text (``thumbnail[:size=HxW,patch=P]``, ``raw``, ``hog``)."""
    from ..datasets._descriptor_spec import parse_descriptor

    try:
        return parse_descriptor(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def cache_folder(args):
    """``--cache DIR``, or ``skvprseq-cache`` beside the output folder: in the folder's parent,
    so that the next run's new output folder finds it."""
    from ..datasets._descriptor_cache import CACHE_FOLDER

    if args.cache is not None:
        return args.cache
    out = Path(args.out) if args.out is not None else Path("output")
    return out.absolute().parent / CACHE_FOLDER


def _shape_text(shape):
    size = f"{shape[1]}x{shape[0]}"
    return size if len(shape) == 2 else f"{size} colour"


def describe_images(args, which, folder):
    """The descriptors of the ``which`` traverse's image folder, by ``--descriptor``, through
    the cache; prints what was described (or read) and the feature count, and records it in
    ``args.described`` for the report."""
    from ..datasets._descriptor_cache import describe_folder
    from ..datasets._descriptor_spec import parse_descriptor

    spec = args.descriptor or parse_descriptor(DEFAULT_DESCRIPTOR)
    described = describe_folder(folder, spec, cache=cache_folder(args))
    n_features = described.descriptors.shape[1]
    images = f"{described.n_images} images of {_shape_text(described.image_shape)}"
    if described.source == "cached":
        how = f"read from the cache {described.entry.parent} (same files, same descriptor)"
    elif described.source in ("stored", "replaced"):
        how = f"described, kept in the cache {described.entry.parent}"
    else:
        how = "described"
    print(f"{which}: {images}, {spec.label}: {n_features} features, {how}")
    size = spec.thumbnail_shape()
    height, width = described.image_shape[:2]
    if size is not None and (size[0] > height or size[1] > width):
        print(
            f"  note: the {width}x{height} images are smaller than the {size[1]}x{size[0]} "
            f"thumbnail of {spec.kind}, so they are upsampled; --descriptor raw describes them "
            f"by their {height * width} pixels, or give a smaller size"
        )
    args.described = {**getattr(args, "described", {}), which: (spec.label, n_features)}
    return described.descriptors


def descriptor_name(args):
    """What the report is called after: the descriptor of the image folders, or ''."""
    described = getattr(args, "described", {})
    if not described:
        return ""
    names = dict.fromkeys(f"{label} ({n} features)" for label, n in described.values())
    return "images described by " + " and ".join(names)
