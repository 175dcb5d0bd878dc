<!-- A panel light showing a sky with a small bright sun (data/scenes/materials/sky.exr:
     the sun is 60, the sky about 0.7) over a floor and a sphere, and no other light:
     where sampling a textured light by its radiance pays (scripts/textured_light.sh). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="96"/>
    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 2.2, 4.5" target="0, 0.3, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.4" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="roughplastic"><float name="alpha" value="0.2"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="2" y="1"/><rotate x="1" angle="60"/><translate y="2.5" z="-1.5"/></transform>
        <emitter type="area">
            <texture name="radiance" type="bitmap">
                <string name="filename" value="../materials/sky.exr"/>
            </texture>
        </emitter>
    </shape>
</scene>
