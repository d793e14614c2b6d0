"""``python -m facers.texture``: regenerate the texture's package data, the generic head's
atlas layout (:func:`facers.texture.atlas.write_generic_layout`), after changing the generic
head or the layout's constants."""

from .atlas import write_generic_layout

if __name__ == "__main__":
    print(f"wrote {write_generic_layout()}")
