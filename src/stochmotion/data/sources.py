"""Where a release comes from: a zip archive, an unpacked folder, or a URL (SPEC 2.4).

A `Source` lists the files it holds (as POSIX paths relative to its root) and
reads them as bytes; preparation never cares which kind it is. A URL is
downloaded once into the cache, with a progress bar, and verified before use.
"""

from __future__ import annotations

import hashlib
import os
import urllib.error
import urllib.parse
import urllib.request
import zipfile
import zlib
from pathlib import Path

from tqdm.auto import tqdm

from stochmotion.data.readers import DataFormatError
from stochmotion.files import atomic_path

_CHUNK = 1 << 20


class DataSourceError(RuntimeError):
    """The source could not be found, downloaded or verified."""


def sha256_of_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def is_url(location: str) -> bool:
    return urllib.parse.urlparse(str(location)).scheme in ("http", "https", "file")


class Source:
    """A release on disk: a zip file or a folder. Use `open_source` to build one."""

    def __init__(self, path: Path, origin: str | None = None):
        self.path = Path(path)
        self.origin = origin or str(path)
        if self.path.is_dir():
            self.kind = "folder"
            self._zip = None
        elif self.path.is_file():
            if not zipfile.is_zipfile(self.path):
                raise DataFormatError(
                    f"{self.path}: not a zip archive; expected a .zip of the release or its unpacked folder"
                )
            self.kind = "zip"
            self._zip = zipfile.ZipFile(self.path)
        else:
            raise DataSourceError(
                f"data source {self.path} does not exist; set data.source to the release's zip, "
                "its unpacked folder, or a URL"
            )

    def members(self) -> list[str]:
        """Every file of the source, as POSIX paths relative to its root, sorted."""
        if self._zip is not None:
            return sorted(info.filename for info in self._zip.infolist() if not info.is_dir())
        return sorted(path.relative_to(self.path).as_posix() for path in self.path.rglob("*") if path.is_file())

    def read(self, member: str) -> bytes:
        if self._zip is not None:
            return self._zip.read(member)
        return (self.path / member).read_bytes()

    def display(self, member: str) -> str:
        """How a member is named in messages: `archive.zip:inner/path` or the file's path."""
        if self._zip is not None:
            return f"{self.path}:{member}"
        return str(self.path / member)

    def fingerprint(self, members: list[str]) -> str:
        """A content hash of the source: the archive's bytes, or every listed file's bytes."""
        if self._zip is not None:
            return sha256_of_file(self.path)
        digest = hashlib.sha256()
        for member in members:
            digest.update(member.encode())
            digest.update(sha256_of_file(self.path / member).encode())
        return digest.hexdigest()

    def close(self) -> None:
        if self._zip is not None:
            self._zip.close()

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_source(location: str | os.PathLike, cache_dir: str | os.PathLike, sha256: str | None = None) -> Source:
    """Resolve `data.source`: a URL is downloaded into `cache_dir/downloads` first."""
    location = str(location)
    if is_url(location):
        path = download(location, Path(cache_dir) / "downloads", sha256=sha256)
        return Source(path, origin=location)
    path = Path(location).expanduser()
    if sha256 is not None and path.is_file():
        _verify_sha256(path, sha256)
    return Source(path)


def download(url: str, directory: Path, sha256: str | None = None) -> Path:
    """Download `url` into `directory` with a progress bar; reuse a verified earlier download.

    The file is written under a temporary name and renamed only once it is
    complete and verified (a readable zip archive, and `sha256` if given), so an
    interrupted download never leaves a file that looks finished.
    """
    name = Path(urllib.parse.urlparse(url).path).name or "download.zip"
    directory.mkdir(parents=True, exist_ok=True)
    target = directory / name
    if target.exists():
        try:
            _verify_archive(target, sha256)
            return target
        except DataSourceError:
            pass  # a stale or different file: fetch it again, replacing it only on success
    try:
        with atomic_path(target) as partial, urllib.request.urlopen(url) as response:
            total = int(response.headers.get("Content-Length") or 0) or None
            with (
                open(partial, "wb") as handle,
                tqdm(total=total, unit="B", unit_scale=True, desc=f"downloading {name}") as bar,
            ):
                while chunk := response.read(_CHUNK):
                    handle.write(chunk)
                    bar.update(len(chunk))
            _verify_archive(partial, sha256, shown_as=url)  # a bad archive is never renamed into place
    except (urllib.error.URLError, OSError) as error:
        raise DataSourceError(f"could not download {url}: {error}") from error
    return target


def _verify_sha256(path: Path, expected: str, shown_as: str | None = None) -> None:
    actual = sha256_of_file(path)
    if actual != expected.lower():
        raise DataSourceError(f"{shown_as or path}: sha256 {actual} does not match the expected {expected}")


def _verify_archive(path: Path, sha256: str | None, shown_as: str | None = None) -> None:
    if sha256 is not None:
        _verify_sha256(path, sha256, shown_as)
    if not zipfile.is_zipfile(path):
        raise DataSourceError(f"{shown_as or path}: the downloaded file is not a zip archive")
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError) as error:
        raise DataSourceError(f"{shown_as or path}: the archive is corrupt ({error})") from error
    if bad is not None:
        raise DataSourceError(f"{shown_as or path}: archive member {bad} is corrupt (CRC mismatch)")
