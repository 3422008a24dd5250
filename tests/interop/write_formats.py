#!/usr/bin/env python3
"""Write a 16-bit grey PNG again with writers Sextant did not write: FITS with astropy, as an
observatory pipeline would (the image's top row last: FITS stores the bottom row first, as ds9
shows it), TIFF and 8-bit PNG with Pillow.

    python3 tests/interop/write_formats.py FRAME.png OUT_DIR      (pip install astropy pillow numpy)

Writes OUT_DIR/uint16.fits (BITPIX 16 with BZERO 32768, astropy's unsigned convention, in the
primary HDU), OUT_DIR/float32_ext.fits (BITPIX -32 in an IMAGE extension after an empty primary
HDU, values in DN as floats), OUT_DIR/frame16.tiff (16-bit grey) and OUT_DIR/frame8.png (the DN
divided by 4, 8-bit grey, as a 10-bit sensor's top 8 bits).
"""
import sys
from pathlib import Path

import numpy as np
from astropy.io import fits
from PIL import Image

png, out = Path(sys.argv[1]), Path(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
img = np.array(Image.open(png)).astype(np.uint16)
bottom_first = np.flipud(img)
fits.PrimaryHDU(bottom_first).writeto(out / "uint16.fits", overwrite=True)
fits.HDUList([fits.PrimaryHDU(), fits.ImageHDU(bottom_first.astype(np.float32))]).writeto(
    out / "float32_ext.fits", overwrite=True)
Image.fromarray(img).save(out / "frame16.tiff")
Image.fromarray((img // 4).astype(np.uint8)).save(out / "frame8.png")
print(img.shape[1], img.shape[0])
