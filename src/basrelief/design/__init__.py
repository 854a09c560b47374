"""What a mint adds to a portrait: the coin's rings (:mod:`.layout`), the portrait's disc and its
truncation (:mod:`.placement`), legends set on the arcs (:mod:`.lettering`), borders (:mod:`.borders`),
the field, all with the draft a die needs (:mod:`.profile`), composed by :mod:`.coin`; and the
inscription side (:mod:`.reverse`)."""

from .coin import design_heights
from .layout import CoinLayout, coin_layout, layout_for
from .placement import disc, portrait_circle

__all__ = ["design_heights", "coin_layout", "layout_for", "CoinLayout", "portrait_circle", "disc"]
