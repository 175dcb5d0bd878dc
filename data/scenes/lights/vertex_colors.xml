<!-- An area light whose radiance is its mesh's vertex colours (a PLY with r, g, b per
     vertex, read as the mesh attribute vertex_color), seen directly and lighting a
     floor and a rough plastic sphere, beside a constant sphere light. Direct light,
     by BSDF sampling only by default: Mitsuba 3.9.1 crashes (a segmentation fault)
     when it samples a light whose radiance is a mesh attribute, so its reference is
     made this way; kestrel's test renders with es=1 (light sampling too, by MIS). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="96"/>
    <default name="es" value="0"/>
    <default name="bs" value="1"/>
    <integrator type="direct">
        <integer name="emitter_samples" value="$es"/>
        <integer name="bsdf_samples" value="$bs"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 1.2, 4" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="../geometry/colors.ply"/>
        <transform name="to_world"><scale value="0.8"/><rotate x="1" angle="60"/><translate y="1.3" z="-0.6"/></transform>
        <emitter type="area">
            <texture name="radiance" type="mesh_attribute">
                <string name="name" value="vertex_color"/>
                <float name="scale" value="6"/>
            </texture>
        </emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.6" y="0.4" z="0.4"/>
        <float name="radius" value="0.4"/>
        <bsdf type="roughplastic"><float name="alpha" value="0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.4" y="1.0" z="0.3"/>
        <float name="radius" value="0.4"/>
        <emitter type="area"><rgb name="radiance" value="1, 1, 0.7"/></emitter>
    </shape>
</scene>
